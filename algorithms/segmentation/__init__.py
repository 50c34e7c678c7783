"""Dense textured-fruit segmentation (dissertation chapter 4).

The method of Fulkerson, Vedaldi and Soatto (2009) as chapter 4.2 applies it to pineapples:
superpixel over-segmentation, a dense SIFT descriptor at every pixel
(:mod:`algorithms.segmentation.dsift`), visual words from k-means, per-superpixel
bag-of-words histograms over the superpixel and its graph neighbours classified by an SVM, and an
optional CRF over the superpixel graph.
"""
