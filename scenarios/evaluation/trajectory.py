"""Absolute and relative trajectory errors of an estimated camera path, as ``metrics.json`` keys.

The TUM RGB-D benchmark's two measures (Sturm et al. 2012), computed by the testbed's own
:mod:`algorithms.trajectory_metrics` as ``evo_ape --align`` / ``evo_rpe`` compute them (Grupp,
evo): estimate and truth are associated by time stamp (nearest, within ``max_diff_s``); **ATE**
is the RMSE of the translation differences after a rigid (SE(3), no scale) Umeyama alignment of
the estimate onto the truth; **RPE** compares relative motions over ``delta`` frames (translation
in metres, rotation in degrees), no alignment needed. ``evo`` itself is optional: the tests
compare the two when it is installed.
"""

from __future__ import annotations

from algorithms.trajectory_metrics import trajectory_errors as _trajectory_errors
from algorithms.types import Trajectory

__all__ = ["trajectory_errors"]


def trajectory_errors(estimate: Trajectory, truth: Trajectory, *, max_diff_s: float = 0.02,
                      delta_frames: int = 1) -> dict[str, float | int]:
    """ATE and RPE of ``estimate`` against ``truth`` (module docstring).

    Returns
    -------
    dict
        ``pairs`` (associated poses), ``ate_rmse_m``, ``ate_mean_m``, ``ate_max_m``,
        ``rpe_trans_rmse_m``, ``rpe_rot_rmse_deg`` (over ``delta_frames``), ``rpe_delta_frames``.

    Raises
    ------
    ValidationError
        If the time stamps do not overlap within ``max_diff_s`` (the message names both
        trajectories, their spans and the tolerance), or fewer than 3 poses associate.
    """
    return _trajectory_errors(estimate, truth, max_diff_s=max_diff_s,
                              delta_frames=delta_frames).summary()
