"""The joint EKF as an interacting multiple model of walking and standing (our addition).

People stop, turn and walk on; a constant-velocity model overshoots every stop, and a stop
model lags every walk. The IMM (Blom & Bar-Shalom 1988) runs the joint filter of 3.2.3 twice
over the same navdata and boxes: the fitted constant-velocity model, and a stop model whose
target velocity is held at zero. At each camera frame with a box, each model is updated, its
innovation likelihood ``N(z - h(x); 0, S)`` re-weights the mode probabilities through a Markov
chain (switch rate ``imm_switch_per_s``), the states are mixed for the next cycle, and the
estimate is the probability-weighted combination.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from algorithms.geometry import matrix_from_euler_zyx
from algorithms.localization.joint_ekf import CameraMount, EkfOutput, JointEkf, JointEkfParams
from algorithms.types import BoundingBox, NavdataSample

__all__ = ["ImmJointEkf", "make_joint_filter"]


def make_joint_filter(mount: CameraMount, params: JointEkfParams) -> JointEkf | ImmJointEkf:
    """The joint filter ``params`` asks for: :class:`ImmJointEkf` when ``params.imm``."""
    return ImmJointEkf(mount, params) if params.imm else JointEkf(mount, params)


class ImmJointEkf:
    """Two joint filters, walking (the given parameters) and standing, mixed as an IMM.

    The same interface as :class:`JointEkf`: :meth:`navdata`, :meth:`box`,
    :meth:`target_in_robot`, :meth:`target_velocity_in_robot`, ``resets``.
    """

    def __init__(self, mount: CameraMount, params: JointEkfParams) -> None:
        self.params = params
        walk = replace(params, imm=False)
        rho = (0.0, params.imm_stop_noise_scale * params.rho[1], *params.rho[2:])
        stop = replace(walk, stationary_target=True, rho=rho)
        self.models = (JointEkf(mount, walk), JointEkf(mount, stop))
        for m in self.models:
            m.keep_likelihood = True
        self.mu = np.array([0.5, 0.5])
        self._t: float | None = None

    @property
    def initialized(self) -> bool:
        """Whether a first box has been seen."""
        return self.models[0].initialized

    @property
    def resets(self) -> int:
        """Resets of the walking model (step (f))."""
        return self.models[0].resets

    @property
    def walking_probability(self) -> float:
        """The mode probability of the constant-velocity model."""
        return float(self.mu[0])

    def navdata(self, s: NavdataSample) -> None:
        """Predict both models with one odometry sample."""
        for m in self.models:
            m.navdata(s)

    def box(self, t_s: float, box: BoundingBox | None) -> EkfOutput:
        """A camera frame (``None``: predict only); mixes the models after an update."""
        first = not self.initialized
        outs = [m.box(t_s, box) for m in self.models]
        dt = 0.0 if self._t is None else t_s - self._t
        self._t = t_s
        if first or box is None:
            return self._output(t_s, outs)
        ll = [m.last_log_likelihood for m in self.models]
        if any(v is None for v in ll) or not all(o.updated for o in outs):
            return self._output(t_s, outs)
        p_switch = 1.0 - math.exp(-self.params.imm_switch_per_s * max(dt, 0.0))
        trans = np.array([[1 - p_switch, p_switch], [p_switch, 1 - p_switch]])
        prior = trans.T @ self.mu  # predicted mode probabilities
        lw = np.log(np.maximum(prior, 1e-300)) + np.array(ll, dtype=np.float64)
        w = np.exp(lw - lw.max())
        self.mu = w / w.sum()
        self._mix(trans)
        return self._output(t_s, outs)

    def _mix(self, trans: NDArray[np.float64]) -> None:
        """Interaction: each model restarts from the mixture its Markov predecessors give."""
        xs: list[NDArray[np.float64]] = []
        ps: list[NDArray[np.float64]] = []
        for m in self.models:
            assert m.x is not None and m.P is not None
            xs.append(m.x)
            ps.append(m.P)
        c = trans.T @ self.mu
        new = []
        for j in range(2):
            wij = trans[:, j] * self.mu / max(c[j], 1e-300)  # P(was i | now j)
            x0 = sum(wij[i] * xs[i] for i in range(2))
            p0 = sum(wij[i] * (ps[i] + np.outer(xs[i] - x0, xs[i] - x0)) for i in range(2))
            new.append((x0, p0))
        for m, (x0, p0) in zip(self.models, new):
            m.x, m.P = np.asarray(x0), np.asarray(p0)

    def _combined(self) -> NDArray[np.float64]:
        a, b = self.models[0].x, self.models[1].x
        assert a is not None and b is not None
        return self.mu[0] * a + self.mu[1] * b

    def _output(self, t_s: float, outs: list[EkfOutput]) -> EkfOutput:
        return EkfOutput(t_s, self.target_in_robot(), outs[0].updated,
                         any(o.reset for o in outs))

    def target_in_robot(self) -> NDArray[np.float64]:
        """The combined target position in the robot's body frame."""
        if not self.initialized:
            return np.full(3, np.nan)
        x = self._combined()
        r = matrix_from_euler_zyx(x[9], x[10], x[11])
        return r.T @ (x[0:3] - x[6:9])

    def target_velocity_in_robot(self) -> NDArray[np.float64]:
        """The combined target velocity in the robot's body axes."""
        if not self.initialized:
            return np.full(3, np.nan)
        x = self._combined()
        r = matrix_from_euler_zyx(x[9], x[10], x[11])
        return r.T @ x[3:6]
