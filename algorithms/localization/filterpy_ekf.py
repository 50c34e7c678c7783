"""The joint filter's update step through filterpy's ``ExtendedKalmanFilter``.

filterpy is the field's reference EKF. Its ``predict`` is linear (``x = F x``), so the nonlinear
transition of Eq. 3.4 is applied here directly and only the measurement update goes through
``ExtendedKalmanFilter.update`` with this module's analytic Jacobian. The tests check that it
agrees with :class:`algorithms.localization.joint_ekf.JointEkf` to numerical precision;
``JointEkf`` runs by default because it is faster (``benchmarks/bench_pursuit_algorithms.py``).
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from algorithms.localization.joint_ekf import (
    N_STATE,
    JointEkf,
    box_measurement,
    measure,
    measurement_jacobian,
    measurement_noise,
)
from algorithms.types import BoundingBox

__all__ = ["FilterpyJointEkf"]


class FilterpyJointEkf(JointEkf):
    """:class:`JointEkf` whose measurement update is filterpy's (reset rule kept).

    The chapter's filter only: our additions (gating, box sanity) are not applied here.
    """

    def _update(self, box: BoundingBox) -> tuple[bool, bool]:
        assert self.x is not None and self.P is not None
        p = self.params
        ekf = ExtendedKalmanFilter(dim_x=N_STATE, dim_z=4)
        ekf.x = self.x.copy()
        ekf.P = self.P.copy()
        prior = self.x.copy()
        ekf.update(box_measurement(box), lambda x: measurement_jacobian(x, self.mount, p),
                   lambda x: measure(x, self.mount, p), R=measurement_noise((box.w, box.h), p))
        self.x = np.asarray(ekf.x, dtype=np.float64).ravel()
        self.P = 0.5 * (ekf.P + ekf.P.T)
        if float(np.linalg.norm(self.x - prior)) > p.reset_sigma:
            return self._reset_from(box, prior), True
        return False, True
