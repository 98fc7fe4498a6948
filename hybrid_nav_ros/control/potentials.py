"""Potentials of the paper: attraction V_o (eq. 6–7), barrier B (eq. 9), its derivative B'
(eq. 13) and the mode potential V_q with its gradient (eq. 8, 12, 13). controller.md §4.
"""

from __future__ import annotations

import math
import sys
from typing import Sequence

from .geometry import Vec


def barrier(y: float) -> float:
    """B(y) = (y−1)² ln(1/y) on (0, 1), 0 for y ≥ 1, +∞ for y ≤ 0 (eq. 9).

    Stable form of controller.md §4.2: w = 1 − y, ln(1/y) = −log1p(−w) for w < 0.5.
    """
    if y >= 1.0:
        return 0.0
    if y <= 0.0:
        return math.inf
    w = 1.0 - y
    return w * w * _log_inv(y, w)


def barrier_derivative(y: float) -> float:
    """B'(y) = 2(y−1) ln(1/y) − (y−1)²/y = −w(2 ln(1/y) + w/y) (eq. 13); 0 for y ≥ 1.

    B' → −∞ as y → 0⁺; below y ≈ 5.6e-309 the value leaves the float range, and the most
    negative finite float is returned, so B' is finite on all of y > 0.
    """
    if y >= 1.0:
        return 0.0
    if y <= 0.0:
        return -math.inf
    w = 1.0 - y
    return max(-w * (2.0 * _log_inv(y, w) + w / y), -sys.float_info.max)


def _log_inv(y: float, w: float) -> float:
    """ln(1/y) without cancellation near y = 1."""
    return -math.log1p(-w) if w < 0.5 else -math.log(y)


def attraction(x: Sequence[float], target: Sequence[float], cap: float = 0.0) -> float:
    """V_o(x) = ½|x − x_t|² (eq. 6); with a Huber cap ρ_a > 0, linear beyond ρ_a (§4.1).

    Section numbers are those of docs/controller.md.
    """
    r = math.hypot(x[0] - target[0], x[1] - target[1])
    if cap > 0.0 and r > cap:
        return cap * r - 0.5 * cap * cap
    return 0.5 * r * r


def attraction_gradient(x: Sequence[float], target: Sequence[float], cap: float = 0.0) -> Vec:
    """∇V_o = x − x_t (eq. 7, 14), scaled to length ρ_a beyond the Huber cap."""
    gx, gy = x[0] - target[0], x[1] - target[1]
    if cap > 0.0:
        r = math.hypot(gx, gy)
        if r > cap:
            return (cap * gx / r, cap * gy / r)
    return (gx, gy)


def barrier_term(d: float, length: float, weight: float) -> float:
    """k_B·B(d̃_q/L_b), the barrier of V_q = V_o + k_B·B(d̃_q/L_b) (eq. 8), k_B = κ_B·L_b.

    ``weight`` is κ_B, ``length`` is L_b; +∞ where d̃_q ≤ 0 (outside W_q).
    """
    return weight * length * barrier(d / length)


def barrier_slope(d: float, length: float, weight: float) -> float:
    """∂(k_B·B(d̃/L_b))/∂d̃ = κ_B·B'(d̃/L_b): the factor of ∇d̃_q in ∇V_q (eq. 12–13)."""
    return weight * barrier_derivative(d / length)
