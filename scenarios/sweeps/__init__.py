"""Sweeps: scenarios x parameter overrides x seeds, their runs and their reports.

- :mod:`scenarios.sweeps.spec`: the sweep file (:class:`SweepSpec`) and its expansion into runs;
- :mod:`scenarios.sweeps.run`: running them on a local process pool or Ray, ``results.csv``;
- :mod:`scenarios.sweeps.worker`: one run in a worker process;
- :mod:`scenarios.sweeps.report`: ``testbed report``, metrics against a swept parameter and
  pooled ratios over seeds.

Shipped sweep files live in ``scenarios/library/sweeps/``.
"""

from scenarios.sweeps.report import write_report
from scenarios.sweeps.run import SweepProgress, SweepSummary, run_sweep
from scenarios.sweeps.spec import (
    SWEEPS_DIR,
    PlotSpec,
    SeedRange,
    SweepSpec,
    TotalSpec,
    expand,
    load_sweep,
    resolve_sweep,
    sweep_library,
)

__all__ = ["SWEEPS_DIR", "PlotSpec", "SeedRange", "SweepProgress", "SweepSpec", "SweepSummary",
           "TotalSpec", "expand", "load_sweep", "resolve_sweep", "run_sweep", "sweep_library",
           "write_report"]
