"""Declarative scenarios and their runners.

Runners (:mod:`scenarios.runners`) wire source -> algorithm -> metrics -> report; commands on a
user's own files are in :mod:`scenarios.commands`, sweeps in :mod:`scenarios.sweeps`, and the
``testbed`` command line in :mod:`scenarios.cli`.
"""

from pathlib import Path

#: shipped scenario files (``*.yaml``) and sweep files (``sweeps/*.yaml``)
LIBRARY_DIR = Path(__file__).parent / "library"
#: shipped parameter files (the calibrated ``quickblaze.yaml``, the fitted ``joint_ekf.yaml``)
PARAMS_DIR = Path(__file__).parent / "params"
