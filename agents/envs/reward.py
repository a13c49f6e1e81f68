"""Reward terms of the meshing environment (paper section 3.1.4), one small function each.

    R = (eta_e + eta_b - 1) + P_speed + P_valence
    eta_b = phi_angle * phi_narrow * phi_smooth
    phi_smooth = 0.6 * Q_ang + 0.4 * Q_met

Where the paper leaves a term open, the choice made here is written in its docstring.
Also the reference-vertex priority score S(v) of section 3.1.1.
"""

from __future__ import annotations

import numpy as np

from agents.geometry.quality import scaled_jacobian

__all__ = [
    "INV_GOLDEN",
    "element_quality",
    "narrowness_ratio",
    "phi_narrow",
    "q_ang",
    "q_met",
    "phi_smooth",
    "phi_angle",
    "speed_penalty",
    "valence_penalty",
    "step_reward",
    "priority_score",
]

#: lambda of the priority score: the inverse golden ratio
INV_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def element_quality(quad: np.ndarray) -> float:
    """eta_e: the scaled Jacobian of a ``(4, 2)`` counter-clockwise quad, clipped to [0, 1].

    "Normalised to [0, 1]" is read as clipping: an inverted or degenerate quad scores 0.
    """
    return float(np.clip(scaled_jacobian(quad, np.array([[0, 1, 2, 3]]))[0], 0.0, 1.0))


def narrowness_ratio(points: np.ndarray, ref: int, neighbours: np.ndarray, l_local: float) -> float:
    """rho = min distance from the reference vertex to boundary vertices other than itself and
    its immediate neighbours, over ``2 * l_local`` (inf when there are no such vertices)."""
    mask = np.ones(len(points), dtype=bool)
    mask[ref] = False
    mask[np.asarray(neighbours, dtype=int)] = False
    if not mask.any():
        return float("inf")
    d = np.linalg.norm(points[mask] - points[ref], axis=1).min()
    return float(d / (2.0 * l_local))


def phi_narrow(rho: float) -> float:
    """1 when rho >= 1, rho on [0.5, 1), 0.3 rho below 0.5 (the paper's piecewise barrier)."""
    if rho >= 1.0:
        return 1.0
    if rho >= 0.5:
        return float(rho)
    return float(0.3 * rho)


def q_ang(angles: np.ndarray) -> float:
    """Q_ang = 1 - min(1, max_i |theta_i - pi| / (pi / 2)) over the boundary angles near the new
    element."""
    dev = float(np.max(np.abs(np.asarray(angles, dtype=float) - np.pi)))
    return 1.0 - min(1.0, dev / (np.pi / 2))


def q_met(lengths: np.ndarray, l_target: float) -> float:
    """Q_met = exp(-(sigma/mu + 0.5 |mu - l_target| / l_target)) of nearby boundary edge lengths."""
    le = np.asarray(lengths, dtype=float)
    mu = float(le.mean())
    sigma = float(le.std())
    return float(np.exp(-(sigma / mu + 0.5 * abs(mu - l_target) / l_target)))


def phi_smooth(angles: np.ndarray, lengths: np.ndarray, l_target: float) -> float:
    """phi_smooth = 0.6 Q_ang + 0.4 Q_met."""
    return 0.6 * q_ang(angles) + 0.4 * q_met(lengths, l_target)


def phi_angle(new_angles: np.ndarray) -> float:
    """The angular-deviation factor of eta_b.

    The paper names it without a formula; here it is the smallest interior angle the step leaves
    on the front at the element's two ends, over a right angle, capped at 1: a step that leaves
    a sliver-sharp corner behind is penalised in proportion.
    """
    return float(min(1.0, np.min(np.asarray(new_angles, dtype=float)) / (np.pi / 2)))


def speed_penalty(area: float, a_min: float, a_max: float, scale: float = 1.0) -> float:
    """P_speed: 0 inside [a_min, a_max], else minus the relative distance to the range, at
    most ``scale`` in size."""
    if area < a_min:
        return -min(scale, (a_min - area) / a_min)
    if area > a_max:
        return -min(scale, (area - a_max) / a_max)
    return 0.0


def valence_penalty(valences: np.ndarray, limit: int = 4, per_vertex: float = 0.1) -> float:
    """P_valence: ``-per_vertex`` for every vertex of the new element above ``limit``."""
    return -per_vertex * float(np.sum(np.asarray(valences) > limit))


def step_reward(eta_e: float, eta_b: float, p_speed: float, p_valence: float, weight: float = 1.0) -> float:
    """R = w (eta_e + eta_b - 1) + P_speed + P_valence, w = 1 as in the paper.

    With w = 1 every element earns about the same, so a return grows with the number of elements
    and an agent learns to make more, smaller ones (phase 2 of the training showed it). The
    environment's ``area_weighted`` option sets w = min(1, area / L_target^2): an element
    smaller than the target earns in proportion to its area, so splitting one into several
    pays nothing."""
    return weight * (eta_e + eta_b - 1.0) + p_speed + p_valence


def priority_score(
    angles: np.ndarray,
    mean_lengths: np.ndarray,
    l_target: float,
    original: np.ndarray | None = None,
    original_weight: float = 0.8,
    lam: float = INV_GOLDEN,
) -> np.ndarray:
    """S(v) = lam * theta + (1 - lam) * |l_bar - L| / L for every front vertex (lowest first).

    Vertices of the original boundary are multiplied by ``original_weight`` (< 1 makes them
    chosen earlier, so the best elements lie along the original boundary).
    """
    s = lam * np.asarray(angles, dtype=float) + (1 - lam) * np.abs(
        np.asarray(mean_lengths, dtype=float) - l_target
    ) / l_target
    if original is not None:
        s = np.where(np.asarray(original, dtype=bool), s * original_weight, s)
    return s
