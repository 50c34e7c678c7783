"""Bodies of the ``testbed`` commands that run on a user's own files.

``fire`` (a video or camera), ``pursue`` (a video or OTB sequence with odometry), ``reconstruct``
(a TUM RGB-D folder), ``segment`` (image + mask folders) and ``count`` (image folders). Each is
an importable function that returns a typed result; :mod:`scenarios.cli` parses the arguments
and prints its summary.
"""
