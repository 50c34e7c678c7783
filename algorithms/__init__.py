"""Pure computation for the five algorithm families.

Nothing in this package imports MuJoCo, Gymnasium or the other packages of the repository; it takes
numpy arrays and the small typed records of :mod:`algorithms.types`, so recorded and simulated data
go through the same code (see ``ARCHITECTURE.md``).
"""
