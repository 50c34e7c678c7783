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
#: the repository root (scenario settings name files relative to it)
REPO_ROOT = Path(__file__).resolve().parent.parent


def repo_path(text: str) -> Path:
    """A path from a scenario setting: absolute as given, relative from :data:`REPO_ROOT`."""
    p = Path(text)
    return p if p.is_absolute() else REPO_ROOT / p
