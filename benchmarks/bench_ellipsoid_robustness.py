"""Robustness curves of the ellipsoid fits (6.2.4).

See :mod:`scenarios.runners.ellipsoid_robustness`.

Run: ``python benchmarks/bench_ellipsoid_robustness.py [--seeds 5] [--out DIR] [--points 2000]``.
"""

from scenarios.runners.ellipsoid_robustness import main

if __name__ == "__main__":
    main()
