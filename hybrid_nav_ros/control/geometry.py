"""Geometry of controller.md §3: obstacles, detection, the obstacle frame and the wedge distance
d̃_q.

The forbidden set for mode q is the rounded 45° cone ``H_q = C0_q ⊕ r_s·B̄`` with apex at the
stored obstacle centre ℓ and axis along ±e2 of the obstacle frame, whose e1 points from ℓ to
the target (controller.md §3.2–3.3). The allowed (wedge) set of the paper is ``W_q = R² ∖ int
H_q``.
:func:`wedge_distance` is the exact signed distance to H_q and its gradient (controller.md §3.4):
the
paper's ``d̃_q(x, ℓ)``, positive inside W_q.

Scalar code on Python floats: the controller evaluates a handful of points per tick, where
numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from ..errors import HybridNavError

INV_SQRT2 = 1.0 / math.sqrt(2.0)
Vec = tuple[float, float]


@dataclass(frozen=True)
class Obstacles:
    """Detected (or true) obstacles as capsules ``Ō_i = S_i ⊕ ρ_i·B̄`` (REAL_WORLD R2), with ids.

    ``S_i`` is the segment ``[o_i − h_i, o_i + h_i]`` of centre ``o_i`` (``centres``) and half
    axis ``h_i`` (``half_axes``); a disk has ``h_i = 0``, so ``S_i = {o_i}`` and ``ρ_i`` is the
    paper's safety radius b_o,i. ``radii`` holds ρ_i: the physical radius (0 for a wall) grown
    by the robot radius and the margin. Ids identify an obstacle across ticks (perception track
    ids, or world indices), so the stored ℓ can be recognised (controller.md §5.2 "Obstacle
    identity").
    """

    centres: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ids: tuple[int, ...] = ()
    half_axes: np.ndarray | None = None

    def __post_init__(self) -> None:
        centres = np.asarray(self.centres, dtype=float).reshape(-1, 2)
        radii = np.asarray(self.radii, dtype=float).reshape(-1)
        ids = tuple(int(i) for i in self.ids) or tuple(range(len(centres)))
        half_axes = (np.zeros_like(centres) if self.half_axes is None
                     else np.asarray(self.half_axes, dtype=float).reshape(-1, 2))
        if len(radii) != len(centres) or len(ids) != len(centres) \
                or len(half_axes) != len(centres):
            raise HybridNavError('obstacles: centres, radii, ids and half_axes must have equal '
                                 'lengths')
        if len(set(ids)) != len(ids):
            raise HybridNavError('obstacles: ids must be unique')
        object.__setattr__(self, 'centres', centres)
        object.__setattr__(self, 'radii', radii)
        object.__setattr__(self, 'ids', ids)
        object.__setattr__(self, 'half_axes', half_axes)
        object.__setattr__(self, '_finite', bool(np.isfinite(centres).all()
                                                 and np.isfinite(radii).all()
                                                 and np.isfinite(half_axes).all()))

    @classmethod
    def from_points(cls, points: Iterable[Sequence[float]], radius: float,
                    ids: Iterable[int] | None = None) -> 'Obstacles':
        """Disks of one common radius (the paper's b_o)."""
        centres = np.asarray(list(points), dtype=float).reshape(-1, 2)
        return cls(centres, np.full(len(centres), float(radius)),
                   tuple(ids) if ids is not None else ())

    @classmethod
    def from_segments(cls, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray,
                      ids: Iterable[int] | None = None) -> 'Obstacles':
        """Capsules ``[a_i, b_i] ⊕ ρ_i·B̄`` from their segment end points (a = b: a disk)."""
        a = np.asarray(starts, dtype=float).reshape(-1, 2)
        b = np.asarray(ends, dtype=float).reshape(-1, 2)
        return cls(0.5 * (a + b), radii, tuple(ids) if ids is not None else (), 0.5 * (b - a))

    @classmethod
    def trusted(cls, centres: np.ndarray, radii: np.ndarray, ids: tuple[int, ...],
                half_axes: np.ndarray | None = None) -> 'Obstacles':
        """Obstacles from arrays already in the form ``__post_init__`` produces, unchecked.

        For per-scan hot paths whose output is valid by construction (the scan tracker):
        ``centres`` float (m, 2), ``radii`` float (m,), ``ids`` a tuple of m unique ints,
        ``half_axes`` float (m, 2) or None for disks. Skips the conversions and checks (about
        5 µs a call); the values must be finite.
        """
        obstacles = object.__new__(cls)
        object.__setattr__(obstacles, 'centres', centres)
        object.__setattr__(obstacles, 'radii', radii)
        object.__setattr__(obstacles, 'ids', ids)
        object.__setattr__(obstacles, 'half_axes',
                           np.zeros_like(centres) if half_axes is None else half_axes)
        object.__setattr__(obstacles, '_finite', True)
        return obstacles

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def segment_starts(self) -> np.ndarray:
        """a_i = o_i − h_i, the first end point of each capsule's segment (m, 2)."""
        return self.centres - self.half_axes

    @property
    def segment_ends(self) -> np.ndarray:
        """b_i = o_i + h_i, the second end point of each capsule's segment (m, 2)."""
        return self.centres + self.half_axes

    def is_finite(self) -> bool:
        """True when every centre, radius and half axis is finite (checked once, at creation)."""
        return self._finite

    def has_segments(self) -> bool:
        """True when some obstacle is a capsule of positive length (not a disk)."""
        return bool(len(self) and np.any(self.half_axes))

    def distances(self, x: Sequence[float]) -> np.ndarray:
        """dist(x, Ō_i) for every obstacle: distance to S_i minus ρ_i, negative inside (R2)."""
        return segment_distances(x, self.segment_starts, self.segment_ends) - self.radii

    def clearance(self, x: Sequence[float]) -> float:
        """Distance from x to the nearest obstacle boundary, negative inside (inf if none)."""
        if not len(self):
            return math.inf
        if not self.has_segments():
            d = np.hypot(self.centres[:, 0] - x[0], self.centres[:, 1] - x[1]) - self.radii
            return float(d.min())
        return float(self.distances(x).min())


def segment_distances(x: Sequence[float], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance from point x to each segment [a_i, b_i] (a_i = b_i: to the point)."""
    p = np.asarray(x, dtype=float)[:2]
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    s = np.einsum('ij,ij->i', p - a, ab) / np.where(length2 > 0.0, length2, 1.0)
    nearest = a + np.clip(s, 0.0, 1.0)[:, None] * ab
    return np.hypot(p[0] - nearest[:, 0], p[1] - nearest[:, 1])


@dataclass(frozen=True)
class ObstacleFrame:
    """Frame of controller.md §3.2 at ℓ: e1 = (x_t − ℓ)/|x_t − ℓ|, e2 = e1 rotated by +90°."""

    origin: Vec
    e1: Vec

    @classmethod
    def toward(cls, ell: Sequence[float], target: Sequence[float]) -> 'ObstacleFrame':
        """Frame at ℓ whose e1 points at the target (world +x if they coincide)."""
        dx, dy = target[0] - ell[0], target[1] - ell[1]
        n = math.hypot(dx, dy)
        e1 = (dx / n, dy / n) if n > 0.0 else (1.0, 0.0)
        return cls((float(ell[0]), float(ell[1])), e1)

    @property
    def e2(self) -> Vec:
        return (-self.e1[1], self.e1[0])

    def to_local(self, x: Sequence[float]) -> Vec:
        """y = (e1·(x−ℓ), e2·(x−ℓ))."""
        rx, ry = x[0] - self.origin[0], x[1] - self.origin[1]
        c, s = self.e1
        return (c * rx + s * ry, -s * rx + c * ry)

    def to_world_vector(self, g: Sequence[float]) -> Vec:
        """A local vector g1·e1 + g2·e2 in world coordinates."""
        c, s = self.e1
        return (c * g[0] - s * g[1], s * g[0] + c * g[1])

    def to_world_point(self, y: Sequence[float]) -> Vec:
        """ℓ + y1·e1 + y2·e2."""
        v = self.to_world_vector(y)
        return (self.origin[0] + v[0], self.origin[1] + v[1])


def cone_side(q: int) -> float:
    """s = +1 for q = 1 (forbidden cone above, pass on the −e2 side), −1 for q = 2."""
    if q not in (1, 2):
        raise HybridNavError(f'q must be 1 or 2, got {q!r}')
    return 1.0 if q == 1 else -1.0


def wedge_distance_local(y: Sequence[float], q: int, r_s: float) -> tuple[float, Vec]:
    """Signed distance d̃_q to H_q and its gradient, in the obstacle frame (controller.md §3.4).

    With z = (y1, s·y2): inside the cone C0 (z2 ≥ |z1|) the distance to C0's boundary is
    (z2 − |z1|)/√2 (negative signed); in the apex region (z2 ≤ −|z1|) it is |z|; in the side
    regions (|z1| − z2)/√2. Subtracting r_s gives the distance to the dilation H_q. Value and
    gradient come from the same branch; |∇| = 1 everywhere.
    """
    s = cone_side(q)
    z1, z2 = y[0], s * y[1]
    a1 = abs(z1)
    if z2 >= a1:                                    # inside the cone C0_q
        sd = -(z2 - a1) * INV_SQRT2
        gz = ((1.0 if z1 >= 0.0 else -1.0) * INV_SQRT2, -INV_SQRT2)
    elif z2 <= -a1:                                 # apex region: nearest point is ℓ
        sd = math.hypot(z1, z2)
        m = max(a1, -z2)                            # scale first: with subnormal z the
        n = math.hypot(z1 / m, z2 / m)              # rounded |z| would bend the direction
        gz = (z1 / m / n, z2 / m / n)
    else:                                           # side region: nearest point on an arm
        sd = (a1 - z2) * INV_SQRT2
        gz = ((1.0 if z1 > 0.0 else -1.0) * INV_SQRT2, -INV_SQRT2)
    return sd - r_s, (gz[0], s * gz[1])


def wedge_distance(x: Sequence[float], frame: ObstacleFrame, q: int,
                   r_s: float) -> tuple[float, Vec]:
    """d̃_q(x, ℓ) and ∇_x d̃_q in world coordinates (the paper's eq. (8) argument)."""
    d, g = wedge_distance_local(frame.to_local(x), q, r_s)
    return d, frame.to_world_vector(g)


def wedge_boundary(frame: ObstacleFrame, q: int, r_s: float, arm_length: float,
                   n_arc: int = 24) -> np.ndarray:
    """Boundary polyline of H_q (two 45° arms joined by the arc |y| = r_s), world frame.

    For plots: the arms are the paper's lines x2 = ±(x1 − o1) + b_q with b_1 = −√2 r_s,
    b_2 = +√2 r_s in the obstacle frame (controller.md §3.3).
    """
    s = cone_side(q)
    # The arc spans the apex region's normals, angles -135°..-45° for q = 1 in z-coordinates.
    angles = np.linspace(-0.75 * math.pi, -0.25 * math.pi, n_arc)
    arc = [(r_s * math.cos(a), r_s * math.sin(a)) for a in angles]
    left_tip, right_tip = arc[0], arc[-1]
    far = arm_length * INV_SQRT2
    left = (left_tip[0] - far, left_tip[1] + far)
    right = (right_tip[0] + far, right_tip[1] + far)
    pts_z = [left] + arc + [right]
    return np.array([frame.to_world_point((z1, s * z2)) for z1, z2 in pts_z])
