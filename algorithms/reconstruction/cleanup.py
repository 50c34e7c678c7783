"""k-means cleanup of fruit point clouds before the ellipsoid fit (dissertation 6.2.4).

The chapter: "to eliminate noisy and non-fruit points far from the target point cloud, we
perform clustering of the points in the 3D point cloud using k-means ... we manually set k to be
one more than the number of actual fruits ... we remove the points belonging to the smallest
cluster on the assumption that it contains only noise", and, as future work, "automate the
selection of k (using, for example, the Bayesian Information Criterion (BIC))".

:func:`kmeans_cleanup` does the former for a given ``k``; with ``k=None`` it chooses ``k`` with
:func:`choose_k_bic`. Plain BIC of a Gaussian mixture does not work on these clouds: a fruit's
points lie on a surface, a hollow shell, which a mixture of 3D Gaussians (full or spherical
covariance, or the spherical k-means model of X-means) always fits better with more components,
so BIC picks the largest ``k`` offered even for a single fruit (measured: ``k = 6`` of 1..6 for
one 8.9 x 5.1 cm fruit with 8000 points, and still 5-6 with 500 random points or one point per
2 cm voxel). :func:`choose_k_bic` therefore decides splits X-means style (Pelleg & Moore 2000),
one cluster at a time, but compares the BIC of one Gaussian against two on the projection of the
cluster onto the line through the two 2-means centres (the projection test of G-means, Hamerly &
Elkan 2003): a shell projects to a flat, unimodal profile that two Gaussians do not explain
better, while two separate objects project to two modes. Points are first reduced to one per
occupied voxel, so that BIC counts surface cells rather than sensor samples, which are not
independent draws and whose number would otherwise make any small misfit significant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.cluster import KMeans
from threadpoolctl import threadpool_limits

from algorithms.errors import ValidationError
from algorithms.reconstruction.ellipsoid import generator, points_array

__all__ = ["CleanupParams", "CleanupResult", "choose_k_bic", "kmeans_cleanup"]


@dataclass(frozen=True, kw_only=True)
class CleanupParams:
    """k-means cleanup and the BIC choice of k (dissertation 6.2.4).

    The first paragraph of "Robust Parametric Shape Fitting".

    Attributes
    ----------
    n_init : int
        k-means restarts (scikit-learn ``n_init``); the best of them by inertia is kept. 10 is
        scikit-learn's classic default.
    max_iter : int
        Lloyd iterations per restart (scikit-learn's default 300).
    k_max : int
        Largest ``k`` :func:`choose_k_bic` may return.
    voxel_m : float
        Edge of the voxels whose occupied cells (their centroids) are the samples of the BIC,
        metres. 1 cm: a fruit (semi-axes 5-9 cm, Table 6.1) covers a few hundred cells, while a
        640x480 sensor at 1 m samples about 40 points per cm^2, far more than independent draws.
    min_split_cells : int
        Clusters with fewer cells than this are not split further.
    auto_noise_max_ratio : float
        Only with ``k`` chosen by BIC: the smallest cluster is removed only when it has at most
        this fraction of the points of the largest (a noise patch, not a second fruit); BIC counts
        every separate group, fruit or not, so a cloud of two clean fruits gives ``k = 2`` and
        must keep both. With ``k`` given (the chapter's ``fruits + 1``) the smallest cluster is
        always removed.
    """

    n_init: int = 10
    max_iter: int = 300
    k_max: int = 8
    voxel_m: float = 0.01
    min_split_cells: int = 10
    auto_noise_max_ratio: float = 0.1

    def __post_init__(self) -> None:
        for name in ("n_init", "max_iter", "k_max", "min_split_cells"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValidationError(f"CleanupParams.{name}: expected a positive integer, got "
                                      f"{value!r}")
        if not (isinstance(self.voxel_m, int | float) and math.isfinite(self.voxel_m)
                and self.voxel_m > 0):
            raise ValidationError(f"CleanupParams.voxel_m: expected a positive length in "
                                  f"metres, got {self.voxel_m!r}")
        if not (0.0 <= self.auto_noise_max_ratio <= 1.0):
            raise ValidationError(f"CleanupParams.auto_noise_max_ratio: expected a fraction in "
                                  f"[0, 1], got {self.auto_noise_max_ratio!r}")


@dataclass(frozen=True, eq=False)
class CleanupResult:
    """Outcome of :func:`kmeans_cleanup`.

    Attributes
    ----------
    kept : (N,) bool ndarray
        Points outside the removed cluster.
    labels : (N,) int ndarray
        Cluster of every point, numbered by decreasing size (0 = largest).
    cluster_sizes : (k,) int ndarray
        Points per cluster, decreasing.
    removed : int or None
        Label of the removed cluster (the smallest), ``None`` when nothing was removed.
    k : int
        Number of clusters.
    k_from_bic : bool
        Whether ``k`` was chosen by :func:`choose_k_bic`.
    """

    kept: NDArray[np.bool_]
    labels: NDArray[np.int64]
    cluster_sizes: NDArray[np.int64]
    removed: int | None
    k: int
    k_from_bic: bool

    def clusters(self, points: ArrayLike) -> list[NDArray[np.float64]]:
        """The points of each kept cluster, largest first (one cloud per fruit).

        Parameters
        ----------
        points : (N, 3) float ndarray
            The points given to :func:`kmeans_cleanup`.

        Returns
        -------
        list of (M_i, 3) float ndarray
        """
        p = _points(points, min_points=0)
        if p.shape[0] != self.labels.shape[0]:
            raise ValidationError(f"points: expected the {self.labels.shape[0]} points that were "
                                  f"clustered, got {p.shape[0]}")
        return [p[self.labels == j] for j in range(self.k) if j != self.removed]


def _points(points: ArrayLike, name: str = "points", min_points: int = 1) -> NDArray:
    return points_array(points, name, min_points)


_generator = generator


def _seed(gen: np.random.Generator) -> int:
    """A scikit-learn ``random_state`` drawn from ``gen``."""
    return int(gen.integers(2**31 - 1))


def _voxel_centroids(p: NDArray, voxel_m: float) -> NDArray:
    """Centroid of the points of every occupied voxel (sorted by voxel index)."""
    key = np.floor((p - p.min(axis=0)) / voxel_m).astype(np.int64)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    return np.stack([np.bincount(inverse, p[:, j]) / counts for j in range(3)], axis=1)


def _kmeans(points: NDArray, k: int, seed: int, params: CleanupParams) -> KMeans:
    """scikit-learn k-means, single-threaded.

    Clouds of a few fruits are small (1e3-1e5 points), where one OpenMP thread is as fast as
    several, and several spin-wait badly on a busy machine (measured: 1 s instead of 0.02 s for
    10 restarts on 10k points with one of two cores taken).
    """
    with threadpool_limits(limits=1, user_api="openmp"):
        return KMeans(k, n_init=params.n_init, max_iter=params.max_iter,
                      random_state=seed).fit(points)


def _gaussian_loglik(x: NDArray) -> float:
    """Maximum log-likelihood of a 1D Gaussian fitted to ``x``."""
    var = max(float(np.var(x)), 1e-18)
    return -0.5 * x.size * (math.log(2.0 * math.pi * var) + 1.0)


def _split_gain(cells: NDArray, seed: int, params: CleanupParams) -> tuple[float, NDArray]:
    """BIC(one Gaussian) - BIC(two) on the projection onto the 2-means axis, and the labels."""
    km = _kmeans(cells, 2, seed, params)
    labels = km.labels_
    axis = km.cluster_centers_[1] - km.cluster_centers_[0]
    norm = float(np.linalg.norm(axis))
    n = cells.shape[0]
    n1 = int(np.count_nonzero(labels))
    n0 = n - n1
    if norm == 0.0 or min(n0, n1) < 2:
        return -math.inf, labels
    x = cells @ (axis / norm)
    ll_one = _gaussian_loglik(x)
    ll_two = (_gaussian_loglik(x[labels == 0]) + _gaussian_loglik(x[labels == 1])
              + n0 * math.log(n0 / n) + n1 * math.log(n1 / n))
    # parameters: mean and variance; two means, two variances and a weight
    bic_one = -2.0 * ll_one + 2 * math.log(n)
    bic_two = -2.0 * ll_two + 5 * math.log(n)
    return bic_one - bic_two, labels


def choose_k_bic(
    points: ArrayLike, k_max: int | None = None, *, rng: np.random.Generator | int,
    params: CleanupParams = CleanupParams(),
) -> int:
    """Number of separate point groups, by BIC split decisions (X-means style).

    The points are reduced to one per occupied ``params.voxel_m`` voxel. Starting from a single
    cluster, each cluster is split by 2-means; the split's gain is ``BIC(1) - BIC(2)`` of a 1D
    Gaussian model of the cluster projected onto the line through the two centres (one Gaussian,
    2 parameters, against a two-component mixture with the 2-means assignment, 5 parameters,
    ``BIC = -2 log L + p log n``). The split with the largest positive gain is made, until no
    split gains or ``k_max`` clusters exist. See the module notes for why the BIC of 3D
    Gaussians is not used.

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres.
    k_max : int, optional
        Largest ``k`` returned; ``params.k_max`` when omitted.
    rng : numpy.random.Generator or int
        Seeds the 2-means restarts.
    params : CleanupParams

    Returns
    -------
    int
        ``k`` in ``1 .. k_max``.

    References
    ----------
    Dissertation 6.2.4 (future work: "automate the selection of k (using ... BIC)"). Pelleg, D.
    & Moore, A. (2000). X-means. ICML. Hamerly, G. & Elkan, C. (2003). Learning the k in
    k-means. NIPS.
    """
    p = _points(points)
    if k_max is None:
        k_max = params.k_max
    if isinstance(k_max, bool) or not isinstance(k_max, int | np.integer) or k_max < 1:
        raise ValidationError(f"k_max: expected a positive integer, got {k_max!r}")
    seed = _seed(_generator(rng))
    cells = _voxel_centroids(p, params.voxel_m)
    clusters: list[NDArray] = [cells]
    gains: list[tuple[float, NDArray] | None] = [None]
    while len(clusters) < k_max:
        for i, c in enumerate(clusters):
            if gains[i] is None:
                gains[i] = (_split_gain(c, seed, params) if c.shape[0] >= params.min_split_cells
                            else (-math.inf, np.zeros(c.shape[0], dtype=np.int64)))
        ready = [g for g in gains if g is not None]            # the loop above set them all
        best = max(range(len(clusters)), key=lambda j: ready[j][0])
        gain, labels = ready[best]
        if not gain > 0:
            break
        parent = clusters.pop(best)
        gains.pop(best)
        clusters += [parent[labels == 0], parent[labels == 1]]
        gains += [None, None]
    return len(clusters)


def kmeans_cleanup(
    points: ArrayLike, k: int | None = None, *, rng: np.random.Generator | int,
    params: CleanupParams = CleanupParams(),
) -> CleanupResult:
    """Cluster the points with k-means and drop the smallest cluster as noise (6.2.4).

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres.
    k : int, optional
        Number of clusters, the chapter's "one more than the number of actual fruits" (>= 2);
        the smallest cluster is removed. When omitted, ``k`` is chosen by :func:`choose_k_bic`
        and the smallest cluster is removed only when ``k > 1`` and it is small
        (``params.auto_noise_max_ratio``).
    rng : numpy.random.Generator or int
        Seeds k-means (and the BIC choice); the same seed gives the same result.
    params : CleanupParams

    Returns
    -------
    CleanupResult
        ``kept`` mask, size-ordered ``labels`` and ``cluster_sizes``, the removed label;
        :meth:`CleanupResult.clusters` gives one cloud per kept cluster.

    Raises
    ------
    ValidationError
        For malformed points, ``k < 2`` or fewer points than clusters.

    References
    ----------
    Dissertation 6.2.4, "Robust Parametric Shape Fitting", first paragraph; 6.3.1 (k-means
    before the direct fit too).
    """
    p = _points(points)
    if not isinstance(params, CleanupParams):
        raise ValidationError(f"params: expected CleanupParams, got {type(params).__name__}")
    gen = _generator(rng)
    from_bic = k is None
    if k is None:
        k = choose_k_bic(p, params.k_max, rng=gen, params=params)
    elif isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 2:
        raise ValidationError(f"k: expected an integer >= 2 (fruits + 1), got {k!r}")
    k = int(k)
    n = p.shape[0]
    if n < k:
        raise ValidationError(f"points: expected at least k={k} points, got {n}")
    if k == 1:
        return CleanupResult(np.ones(n, dtype=bool), np.zeros(n, dtype=np.int64),
                             np.array([n], dtype=np.int64), None, 1, from_bic)
    km = _kmeans(p, k, _seed(gen), params)
    raw_sizes = np.bincount(km.labels_, minlength=k)
    order = np.argsort(-raw_sizes, kind="stable")       # new label j = old label order[j]
    relabel = np.empty(k, dtype=np.int64)
    relabel[order] = np.arange(k)
    labels = relabel[km.labels_]
    sizes = raw_sizes[order].astype(np.int64)
    removed: int | None = k - 1
    if from_bic and sizes[-1] > params.auto_noise_max_ratio * sizes[0]:
        removed = None
    kept = labels != removed if removed is not None else np.ones(n, dtype=bool)
    return CleanupResult(kept, labels, sizes, removed, k, from_bic)
