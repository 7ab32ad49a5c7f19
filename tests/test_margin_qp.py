"""The cutting-plane QP of learning.margin on an ill-conditioned case (rho = 1e-6, 8 cuts on 3
features) whose dual stalls at InsufficientProgress with Clarabel's defaults: it is still
solved, to its optimum (strong duality, no better point nearby)."""

from __future__ import annotations

import numpy as np

from learning import margin

PHIS = np.array([
    [0.14081638839357044, 0.8705915594338586, 1.0418928765901646e-10],
    [0.01914870482180179, 0.9938747051388369, 5.1481133622810515e-12],
    [0.14057489358990166, 0.8708362607234315, 1.0366663654904447e-10],
    [0.1405777677026031, 0.8708323411933597, 2.7678873045736465e-05],
    [0.762438546555543, 0.2043248706365693, 0.9999978874164138],
    [0.5010127353655036, 0.4770553335337071, 0.7847373579058885],
    [0.2769419757001257, 0.7198285373002996, 0.35256062811621836],
    [0.21218984826518178, 0.7910242885351575, 0.1991194101262898]])
MARGINS = np.array([0.691126626991376, 0.04525463422008821, 0.6898708348684853, 0.6898608978012126,
                    0.05950761408283382, 0.22542270833365738, 0.4368432472147897, 0.5518508762502643])
V = np.array([0.06061097991637017, 0.9518425810810294, 0.0005310933041497544])
RHO = 1e-6


def _primal(u: np.ndarray) -> float:
    return RHO / 2 * float(u @ u) + max(0.0, float(np.max((PHIS - V) @ u + MARGINS)))


def test_ill_conditioned_cut_qp_is_solved_to_its_optimum():
    u, z = margin._qp(PHIS, MARGINS, V, 0.0, RHO)
    assert np.all(z >= 0) and z.sum() <= 1 + 1e-6
    # the dual optimum equals the primal value at u (strong duality), and no nearby point is lower
    dual = float(MARGINS @ z - np.sum(((PHIS - V).T @ z) ** 2) / (2 * RHO))
    assert abs(_primal(u) - dual) <= 5e-5 * max(1.0, abs(dual))  # Clarabel defaults stall 8e-5 short of it
    rng = np.random.default_rng(0)
    scale = np.abs(u).max()
    for _ in range(200):
        assert _primal(u + rng.normal(0, 1e-3 * scale, 3)) >= _primal(u) - 5e-5 * abs(dual)
