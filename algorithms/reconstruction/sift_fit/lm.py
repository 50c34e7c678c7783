"""Levenberg-Marquardt on the SIFT-differences cost (Madsen et al. 2004, sec. 3.2).

Forward-difference Jacobians in variables scaled to move the surface by ``fd_step_px`` pixels,
and Nielsen's damping update; a step that raises ``chi`` is rejected and retried with more
damping.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from algorithms.reconstruction.sift_fit.cost import _Problem
from algorithms.reconstruction.sift_fit.params import SiftFitParams

__all__: list[str] = []


def _jacobian(problem: _Problem, theta: NDArray[np.float64], r0: NDArray[np.float64],
              scale: NDArray[np.float64]) -> NDArray[np.float64]:
    """Forward-difference Jacobian (N + 2, 9) in the scaled variables ``theta / scale``.

    Column ``j`` is ``r(theta + scale_j e_j) - r(theta)``: a unit step of a scaled variable.
    """
    jac = np.empty((len(r0), len(theta)))
    for j, h in enumerate(scale):
        t = theta.copy()
        t[j] += h
        jac[:, j] = problem.residuals(t)[0] - r0
    return jac


def _levenberg_marquardt(problem: _Problem, theta: NDArray[np.float64], params: SiftFitParams
                         ) -> tuple[NDArray[np.float64], float, int, bool]:
    """Minimise ``chi``; returns the parameters, the initial ``chi``, accepted steps, converged.

    Madsen et al. (2004, sec. 3.2): ``(J^T J + mu I) h = -J^T r`` with ``mu`` started at
    ``tau max(diag(J^T J))`` and updated from the gain ratio (Nielsen). The variables are scaled
    so that a unit step moves the surface by ``fd_step_px`` pixels whatever the parameter, so one
    ``mu`` damps all of them alike, and directions the cost does not see (the spin of a spheroid
    about its major axis) get no step. A step that raises ``chi`` (for instance by switching a
    penalty on) is rejected and retried with more damping.
    """
    scale = problem.fd_steps(theta)
    r, _ = problem.residuals(theta)
    chi = float(r @ r)
    initial_chi = chi
    iterations = 0
    if params.max_iterations == 0:
        return theta, initial_chi, 0, False
    jac = _jacobian(problem, theta, r, scale)
    jtj, grad = jac.T @ jac, jac.T @ r
    mu, nu = params.initial_damping * float(np.max(np.diag(jtj))), 2.0
    if mu <= 0:
        return theta, initial_chi, 0, True  # flat: no parameter changes chi
    eye = np.eye(len(theta))
    while True:
        step = np.linalg.solve(jtj + mu * eye, -grad)  # mu > 0: positive definite
        if float(np.max(np.abs(step))) * params.fd_step_px < params.step_tolerance_px:
            return theta, initial_chi, iterations, True
        candidate = theta + step * scale
        if problem.step_is_wild(theta, step * scale):
            chi_new, r_new = math.inf, r
        else:
            r_new, _ = problem.residuals(candidate)
            chi_new = float(r_new @ r_new)
        predicted = float(step @ (jtj @ step) + 2.0 * mu * step @ step)
        if chi_new < chi:
            gain = (chi - chi_new) / predicted
            theta, r = candidate, r_new
            decrease, chi = (chi - chi_new) / chi, chi_new
            iterations += 1
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3)
            nu = 2.0
            if decrease < params.cost_tolerance:
                return theta, initial_chi, iterations, True
            if iterations >= params.max_iterations:
                return theta, initial_chi, iterations, False
            jac = _jacobian(problem, theta, r, scale)
            jtj, grad = jac.T @ jac, jac.T @ r
        else:
            mu, nu = mu * nu, nu * 2.0
