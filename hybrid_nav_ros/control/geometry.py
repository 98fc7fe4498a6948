"""Geometry of controller.md §3: obstacles, detection, the obstacle frame and the wedge distance
d̃_q, for disks and for capsules (REAL_WORLD R2).

The forbidden set for mode q is the rounded 45° cone ``H_q = C0_q ⊕ r_s·B̄`` with apex at the
stored obstacle centre ℓ and axis along ±e2 of the obstacle frame, whose e1 points from ℓ to
the target (controller.md §3.2–3.3). The allowed (wedge) set of the paper is
``W_q = R² ∖ int H_q``. :func:`wedge_distance` is the exact signed distance to H_q and its
gradient (controller.md §3.4): the paper's ``d̃_q(x, ℓ)``, positive inside W_q.

For a capsule ``S ⊕ ρ·B̄`` the apex point becomes the segment S: ``H_q = S ⊕ C0_q ⊕ r_s·B̄``
(:func:`capsule_wedge_distance_local`), in the frame of :func:`capsule_frame` (e1 bisects the
angle the capsule subtends at the target); :class:`CapsuleWedge` bundles them for a stored ℓ.
For S = {ℓ} they are the disk functions above (docs/design.md, "Capsule obstacles").

Scalar code on Python floats: the controller evaluates a handful of points per tick, where
numpy's per-call overhead would dominate. The passes over every obstacle or pair of a tick
(the distances dist(x, S_i), a segment's line of sight, the capsules' extra margins, the
overlapping pairs) are compiled kernels (:mod:`hybrid_nav_ros.compiled`) with the arithmetic
of the numpy expressions they stand for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence, TypeVar

import numpy as np

from ..compiled import kernel
from ..errors import HybridNavError

INV_SQRT2 = 1.0 / math.sqrt(2.0)
Vec = tuple[float, float]
T = TypeVar('T')


@dataclass(frozen=True)
class Obstacles:
    """Detected (or true) obstacles as capsules ``Ō_i = S_i ⊕ ρ_i·B̄`` (REAL_WORLD R2), with ids.

    ``S_i`` is the segment ``[o_i − h_i, o_i + h_i]`` of centre ``o_i`` (``centres``) and half
    axis ``h_i`` (``half_axes``); a disk has ``h_i = 0``, so ``S_i = {o_i}`` and ``ρ_i`` is the
    paper's safety radius b_o,i. ``radii`` holds ρ_i: the physical radius (0 for a wall) grown
    by the robot radius and the margin. Ids identify an obstacle across ticks (perception track
    ids, or world indices), so the stored ℓ can be recognised (controller.md §5.2 "Obstacle
    identity"). Immutable, arrays included: the controller keeps lists of an object's values
    while the same object comes in, so build a new one rather than writing into its arrays.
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
        fields = obstacles.__dict__         # the frozen __setattr__, one call a field, costs more
        fields['centres'], fields['radii'], fields['ids'] = centres, radii, ids
        fields['half_axes'] = np.zeros_like(centres) if half_axes is None else half_axes
        fields['_finite'] = True
        return obstacles

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def segment_starts(self) -> np.ndarray:
        """a_i = o_i − h_i, the first end point of each capsule's segment (m, 2; computed
        once, read-only)."""
        return self._ends()[0]

    @property
    def segment_ends(self) -> np.ndarray:
        """b_i = o_i + h_i, the second end point of each capsule's segment (m, 2; computed
        once, read-only)."""
        return self._ends()[1]

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) of every segment, kept with the object (several passes per tick read them)."""
        ends = self.__dict__.get('_segment_ends')
        if ends is None:
            ends = (self.centres - self.half_axes, self.centres + self.half_axes)
            ends[0].flags.writeable = ends[1].flags.writeable = False
            object.__setattr__(self, '_segment_ends', ends)
        return ends

    def is_finite(self) -> bool:
        """True when every centre, radius and half axis is finite (checked once, at creation)."""
        return self._finite

    def has_segments(self) -> bool:
        """True when some obstacle is a capsule of positive length (not a disk).

        Computed once and kept: the controller asks every tick to choose its disk fast path.
        """
        segments = self.__dict__.get('_segments')
        if segments is None:
            segments = bool(len(self) and np.count_nonzero(self.half_axes))
            object.__setattr__(self, '_segments', segments)
        return segments

    def memo(self, key: str, compute: Callable[['Obstacles'], T]) -> T:
        """``compute(self)``, computed on the first call with ``key`` and kept with the object
        (it is immutable): per-scan figures that several ticks on one scan share."""
        kept = self.__dict__.setdefault('_memo', {})
        if key not in kept:
            kept[key] = compute(self)
        return kept[key]

    def surface_distances(self, x: Sequence[float]) -> np.ndarray:
        """dist(x, S_i) for every obstacle (the centre distance for disks: S_i = {o_i})."""
        if not self.has_segments():
            return np.hypot(x[0] - self.centres[:, 0], x[1] - self.centres[:, 1])
        return segment_distances(x, self.segment_starts, self.segment_ends)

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


def segment_distances(x: Sequence[float] | np.ndarray, a: np.ndarray,
                      b: np.ndarray) -> np.ndarray:
    """Euclidean distance from point x to each segment [a_i, b_i] (a_i = b_i: to the point);
    x (n, 2): point x_i to segment i, row for row."""
    p = _points(x)
    nearest = nearest_on_segments(p, a, b)
    return np.hypot(p[..., 0] - nearest[:, 0], p[..., 1] - nearest[:, 1])


def nearest_on_segments(x: Sequence[float] | np.ndarray, a: np.ndarray,
                        b: np.ndarray) -> np.ndarray:
    """The point of each segment [a_i, b_i] nearest to x (or to x_i, row for row), (n, 2)."""
    p = _points(x)
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    s = np.einsum('ij,ij->i', p - a, ab) / np.where(length2 > 0.0, length2, 1.0)
    return a + unit_interval(s)[:, None] * ab


def unit_interval(s: np.ndarray) -> np.ndarray:
    """s clamped to [0, 1], as np.clip does (two ufunc calls: cheaper than its wrappers)."""
    return np.minimum(np.maximum(s, 0.0), 1.0)


def _points(x: Sequence[float] | np.ndarray) -> np.ndarray:
    """x as floats: one point (the first two entries, so a pose will do) or rows (n, 2)."""
    p = np.asarray(x, dtype=float)
    return p if p.ndim == 2 else p[:2]


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point (n, 2) to the one segment [a, b]."""
    ab = b - a
    rel = points - a
    denom = float(ab @ ab)
    s = unit_interval(rel @ ab / denom) if denom > 0.0 else np.zeros(len(rel))
    closest = a + s[:, None] * ab
    return np.hypot(*(points - closest).T)


def segment_segment_distances(p: np.ndarray, q: np.ndarray, a: np.ndarray,
                              b: np.ndarray) -> np.ndarray:
    """Distance from the segment [p, q] to each segment [a_j, b_j] (m, 2); 0 if they meet.
    p, q (m, 2): segment [p_j, q_j] to segment [a_j, b_j], row for row (all pairs at once).

    Two segments meet iff each one's end points lie on opposite sides of (or on) the other's
    line; collinear pairs fall back to the end-point distances, which are exact for them.
    Otherwise the distance is attained at an end point of one of them.
    """
    r = q - p
    e = b - a
    px, py, rx, ry = p[..., 0], p[..., 1], r[..., 0], r[..., 1]
    o1 = rx * (a[:, 1] - py) - ry * (a[:, 0] - px)
    o2 = rx * (b[:, 1] - py) - ry * (b[:, 0] - px)
    o3 = e[:, 0] * (py - a[:, 1]) - e[:, 1] * (px - a[:, 0])
    o4 = e[:, 0] * (q[..., 1] - a[:, 1]) - e[:, 1] * (q[..., 0] - a[:, 0])
    collinear = (o1 == 0.0) & (o2 == 0.0)
    meet = (o1 * o2 <= 0.0) & (o3 * o4 <= 0.0) & ~collinear
    if p.ndim == 1:
        ends = np.minimum.reduce([segment_distances(p, a, b), segment_distances(q, a, b),
                                  point_segment_distances(a, p, q),
                                  point_segment_distances(b, p, q)])
    else:                       # the four end-point distances of every pair in one call
        ends = segment_distances(np.concatenate((p, q, a, b)), np.concatenate((a, a, p, p)),
                                 np.concatenate((b, b, q, q))).reshape(4, -1).min(axis=0)
    return np.where(meet, 0.0, ends)


@kernel
def segment_gap(px: float, py: float, qx: float, qy: float, ax: float, ay: float, bx: float,
                by: float) -> float:
    """:func:`segment_segment_distances` of one pair [p, q], [a, b] given as coordinates
    (compiled: the same arithmetic, so the same value to the bit; called from the compiled
    pair searches of :mod:`.merging`)."""
    rx, ry, ex, ey = qx - px, qy - py, bx - ax, by - ay
    o1 = rx * (ay - py) - ry * (ax - px)
    o2 = rx * (by - py) - ry * (bx - px)
    o3 = ex * (py - ay) - ey * (px - ax)
    o4 = ex * (qy - ay) - ey * (qx - ax)
    if o1 * o2 <= 0.0 and o3 * o4 <= 0.0 and not (o1 == 0.0 and o2 == 0.0):
        return 0.0
    return min(min(point_gap(px, py, ax, ay, bx, by), point_gap(qx, qy, ax, ay, bx, by)),
               min(point_gap(ax, ay, px, py, qx, qy), point_gap(bx, by, px, py, qx, qy)))


@kernel
def overlapping_pairs(centres: np.ndarray, half_axes: np.ndarray, radii: np.ndarray,
                      depth: float) -> np.ndarray:
    """(i, j) rows, i < j (row-major), of the capsules that overlap by more than ``depth``,
    dist(S_i, S_j) < ρ_i + ρ_j − depth, in one compiled pass over the pairs: the
    bounding disks (radius |h| + ρ, in np.hypot's arithmetic) pick the candidates, and the
    distance of those is :func:`segment_gap` between S_i = [o_i − h_i, o_i + h_i] and S_j
    (the end points as Obstacles.segment_starts and segment_ends compute them)."""
    n = len(radii)
    pairs = np.empty((n * (n - 1) // 2, 2), dtype=np.int64)
    reach = np.empty(n)
    for i in range(n):
        reach[i] = math.hypot(half_axes[i, 0], half_axes[i, 1]) + radii[i]
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = math.hypot(centres[i, 0] - centres[j, 0], centres[i, 1] - centres[j, 1])
            if not d < reach[i] + reach[j]:                              # bounding disks
                continue
            ox, oy, hx, hy = centres[i, 0], centres[i, 1], half_axes[i, 0], half_axes[i, 1]
            cx, cy, gx, gy = centres[j, 0], centres[j, 1], half_axes[j, 0], half_axes[j, 1]
            gap = segment_gap(ox - hx, oy - hy, ox + hx, oy + hy,
                              cx - gx, cy - gy, cx + gx, cy + gy)
            if gap < radii[i] + radii[j] - depth:
                pairs[k, 0], pairs[k, 1] = i, j
                k += 1
    return pairs[:k]


@kernel
def segment_clear(px: float, py: float, qx: float, qy: float, centres: np.ndarray,
                  half_axes: np.ndarray, radii: np.ndarray, margin: float) -> bool:
    """True if the segment [p, q] keeps ρ_i + ``margin`` from every S_i = [o_i − h_i,
    o_i + h_i], i.e. ``margin`` from every capsule: :func:`segment_gap` per capsule, in one
    compiled pass that stops at the first capsule too near."""
    for i in range(centres.shape[0]):
        ox, oy, hx, hy = centres[i, 0], centres[i, 1], half_axes[i, 0], half_axes[i, 1]
        if not segment_gap(px, py, qx, qy, ox - hx, oy - hy, ox + hx, oy + hy) \
                >= radii[i] + margin:
            return False
    return True


@kernel
def surface_gaps(x: float, y: float, centres: np.ndarray, half_axes: np.ndarray) -> np.ndarray:
    """dist((x, y), S_i) of every capsule, S_i = [o_i − h_i, o_i + h_i], as
    :func:`segment_distances` computes it from Obstacles.segment_starts and segment_ends
    (:func:`point_gap`), in one compiled pass (per tick: a handful of obstacles, where
    numpy's per-call cost would exceed the arithmetic)."""
    out = np.empty(centres.shape[0])
    for i in range(centres.shape[0]):
        ox, oy, hx, hy = centres[i, 0], centres[i, 1], half_axes[i, 0], half_axes[i, 1]
        out[i] = point_gap(x, y, ox - hx, oy - hy, ox + hx, oy + hy)
    return out


@kernel
def point_gap(x: float, y: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Distance from (x, y) to the segment [a, b] as :func:`segment_distances` computes it
    (compiled math.hypot is the C library's hypot, as np.hypot; Python's math.hypot rounds
    otherwise)."""
    abx, aby = bx - ax, by - ay
    length2 = abx * abx + aby * aby
    nx, ny = ax, ay
    if length2 > 0.0:
        t = min(1.0, max(0.0, ((x - ax) * abx + (y - ay) * aby) / length2))
        nx, ny = ax + t * abx, ay + t * aby
    return math.hypot(x - nx, y - ny)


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


# -- capsules (REAL_WORLD R2): H_q = S ⊕ C0_q ⊕ r_s·B̄ for a segment S ---------------------

def capsule_wedge_distance_local(y: Sequence[float], h: Sequence[float], q: int,
                                 r_s: float) -> tuple[float, Vec]:
    """d̃_q = dist(y, S ⊕ C0_q) − r_s and its unit gradient, S = [−h, h] in the obstacle frame.

    In z = (y1, s·y2) the cone C0 is z2 ≥ |z1|; in the coordinates rotated by 45°,
    u = (z1 + z2)/√2, v = (z2 − z1)/√2, it is the quadrant Q = {u ≥ 0, v ≥ 0}, and S ⊕ Q is
    {w : w ≥ p componentwise for some p ∈ S}. With the end points ±(h_u, h_v):

    * |h2| ≥ |h1| (S within 45° of e2): one end dominates the other, S ⊕ C0_q = p ⊕ C0_q with
      p the end of least z2, and the disk formula of :func:`wedge_distance_local` applies at
      p (for h = 0 exactly that function, p = 0).
    * |h1| > |h2|: with a = |h_u|, b = |h_v| the set is bounded by the ray from P = (−a, b)
      along +v, the segment P–R, R = (a, −b), and the ray from R along +u: the region above
      the half-planes u ≥ −a, v ≥ −b, b·u + a·v ≥ 0. Outside it the nearest point lies on one
      ray, on the segment or at a vertex; inside, the signed distance is the largest of the
      three half-plane distances (a convex polygon). One branch gives value and gradient.
    """
    s = cone_side(q)
    h1, h2 = h[0], h[1]
    hz2 = s * h2
    a, b = abs(INV_SQRT2 * (h1 + hz2)), abs(INV_SQRT2 * (hz2 - h1))
    if abs(h2) >= abs(h1) or a == 0.0 or b == 0.0:      # (a or b is 0 only by underflow)
        sign = 1.0 if hz2 <= 0.0 else -1.0              # the end of least z2 = s·y2
        return wedge_distance_local((y[0] - sign * h1, y[1] - sign * h2), q, r_s)
    z1, z2 = y[0], s * y[1]
    wu, wv = INV_SQRT2 * (z1 + z2), INV_SQRT2 * (z2 - z1)
    norm = math.hypot(a, b)
    sd, gu, gv = _quadrant_sweep_distance(wu, wv, a, b, norm)
    return sd - r_s, (INV_SQRT2 * (gu - gv), s * INV_SQRT2 * (gu + gv))


def _quadrant_sweep_distance(wu: float, wv: float, a: float, b: float,
                             norm: float) -> tuple[float, float, float]:
    """Signed distance from w to [P, R] ⊕ Q, P = (−a, b), R = (a, −b), a, b > 0; gradient."""
    f_left, f_low = -a - wu, -b - wv                    # outward distances to u = −a, v = −b
    f_seg = -(b * wu + a * wv) / norm                   # ... and to the line through P, R
    if f_left <= 0.0 and f_low <= 0.0 and f_seg <= 0.0:  # inside: the nearest face
        if f_seg >= f_left and f_seg >= f_low:
            return f_seg, -b / norm, -a / norm
        if f_low >= f_left:
            return f_low, 0.0, -1.0
        return f_left, -1.0, 0.0
    if f_left > 0.0 and wv >= b:                        # beside the ray from P along +v
        return f_left, -1.0, 0.0
    if f_low > 0.0 and wu >= a:                         # below the ray from R along +u
        return f_low, 0.0, -1.0
    t = ((wu + a) * a - (wv - b) * b) / (2.0 * norm) / norm   # projection on P→R
    if t <= 0.0:
        return _from_vertex(wu + a, wv - b)
    if t >= 1.0:
        return _from_vertex(wu - a, wv + b)
    return f_seg, -b / norm, -a / norm


def _from_vertex(du: float, dv: float) -> tuple[float, float, float]:
    """|d| and d/|d| for the offset d from a vertex (scaled, as in the disk's apex branch)."""
    m = max(abs(du), abs(dv))
    n = math.hypot(du / m, dv / m)
    return m * n, du / m / n, dv / m / n


@dataclass(frozen=True)
class CapsuleWedge:
    """The stored obstacle ℓ = (S, ρ_i) of R2 with its frozen frame and target figures.

    ``frame`` has its origin at the centre of S and e1 along the bisector of the angular
    interval that S ⊕ r_s·B̄ subtends at the target, pointing from the obstacle to the target
    (for a disk: :meth:`ObstacleFrame.toward`). ``half_axis`` is h in that frame (S = [−h, h]),
    ``width`` the interval's angle [rad] (π when the target lies in S ⊕ r_s·B̄), and
    ``target_clearance`` D_t = min_q d̃_q(x_t): the target lies outside H_1 and H_2 iff
    D_t > 0, iff width < 90°.
    """

    frame: ObstacleFrame
    half_axis: Vec
    r_s: float
    width: float
    target_clearance: float

    @classmethod
    def build(cls, centre: Sequence[float], half_axis: Sequence[float], r_s: float,
              target: Sequence[float]) -> 'CapsuleWedge':
        """The wedge data of capsule (centre ± half_axis) ⊕ (r_s − δ)·B̄ for this target."""
        frame, width = capsule_frame(centre, half_axis, r_s, target)
        c, s = frame.e1
        hx, hy = float(half_axis[0]), float(half_axis[1])
        h_local = (c * hx + s * hy, -s * hx + c * hy) if hx or hy else (0.0, 0.0)
        y_t = frame.to_local(target)
        clearance = min(capsule_wedge_distance_local(y_t, h_local, q, r_s)[0] for q in (1, 2))
        return cls(frame, h_local, r_s, width, clearance)

    @property
    def is_disk(self) -> bool:
        """S = {ℓ}: the disk formulas of controller.md §3 apply unchanged."""
        return self.half_axis == (0.0, 0.0)

    @property
    def feasible(self) -> bool:
        """The target lies outside both forbidden sets H_q (D_t > 0)."""
        return self.target_clearance > 0.0

    def distance(self, x: Sequence[float], q: int) -> tuple[float, Vec]:
        """d̃_q(x, ℓ) and ∇_x d̃_q in world coordinates."""
        d, g = capsule_wedge_distance_local(self.frame.to_local(x), self.half_axis, q, self.r_s)
        return d, self.frame.to_world_vector(g)

    def end_passed(self, q: int) -> Vec:
        """The end of S the robot passes in mode q (least s·y2; ties: nearer the target)."""
        s = cone_side(q)
        h1, h2 = self.half_axis
        sign = (1.0 if s * h2 < 0.0 else -1.0) if h2 != 0.0 else (1.0 if h1 >= 0.0 else -1.0)
        return self.frame.to_world_point((sign * h1, sign * h2))

    def boundary(self, q: int, arm_length: float, n_arc: int = 24) -> np.ndarray:
        """Boundary polyline of H_q in the world frame, for plots and markers."""
        s = cone_side(q)
        h1, h2 = self.half_axis
        ends = [(-h1, -h2), (h1, h2)]
        ends.sort(key=lambda e: e[0])                   # the end of least y1 first
        if abs(h2) >= abs(h1):                          # one end dominates: the disk shape
            low = min(ends, key=lambda e: s * e[1])
            ends = [low, low]
        left, right = ends
        pts_z = _rounded_arc((left[0], s * left[1]), (right[0], s * right[1]),
                             self.r_s, arm_length, n_arc)
        return np.array([self.frame.to_world_point((z1, s * z2)) for z1, z2 in pts_z])


def _rounded_arc(left: Vec, right: Vec, r_s: float, arm_length: float,
                 n_arc: int) -> list[Vec]:
    """∂(S ⊕ C0 ⊕ r_s·B̄) in z-coordinates: left arm, arc at the left end, the offset segment,
    arc at the right end, right arm (the arcs span the normals between the faces)."""
    angle_seg = math.atan2(right[1] - left[1], right[0] - left[0]) - 0.5 * math.pi \
        if left != right else -0.5 * math.pi
    arc_left = np.linspace(-0.75 * math.pi, angle_seg, n_arc)
    arc_right = np.linspace(angle_seg, -0.25 * math.pi, n_arc)
    pts = [(left[0] + r_s * math.cos(a), left[1] + r_s * math.sin(a)) for a in arc_left]
    pts += [(right[0] + r_s * math.cos(a), right[1] + r_s * math.sin(a)) for a in arc_right]
    far = arm_length * INV_SQRT2
    return ([(pts[0][0] - far, pts[0][1] + far)] + pts
            + [(pts[-1][0] + far, pts[-1][1] + far)])


def capsule_frame(centre: Sequence[float], half_axis: Sequence[float], r_s: float,
                  target: Sequence[float]) -> tuple[ObstacleFrame, float]:
    """Frame of R2 at the capsule centre and the angle its dilation S ⊕ r_s·B̄ subtends at x_t.

    Seen from x_t each end disk p ⊕ r_s·B̄ covers the directions φ_p ± asin(r_s/|p − x_t|)
    (angles measured from the direction x_t → centre); the capsule, their convex hull, covers
    the hull of the two intervals. e1 points opposite to the interval's bisector. A disk
    (h = 0) gets :meth:`ObstacleFrame.toward` exactly. When x_t lies in S ⊕ r_s·B̄ the interval
    is undefined: e1 then points from the nearest point of S to x_t and the width is π.
    """
    if half_axis[0] == 0.0 and half_axis[1] == 0.0:
        frame = ObstacleFrame.toward(centre, target)
        dist = math.hypot(target[0] - centre[0], target[1] - centre[1])
        return frame, (2.0 * math.asin(r_s / dist) if dist > r_s else math.pi)
    cx, cy = float(centre[0]), float(centre[1])
    e1x, e1y, width = capsule_axis(cx, cy, float(half_axis[0]), float(half_axis[1]), r_s,
                                   float(target[0]), float(target[1]))
    return ObstacleFrame((cx, cy), (e1x, e1y)), width


@kernel
def capsule_axis(cx: float, cy: float, hx: float, hy: float, r_s: float, tx: float,
                 ty: float) -> tuple[float, float, float]:
    """e1 and the width of :func:`capsule_frame` for a capsule of positive length (compiled:
    the automaton takes the extra margin of every capsule of a scan from it)."""
    ax, ay, bx, by = cx - hx, cy - hy, cx + hx, cy + hy
    abx, aby = bx - ax, by - ay
    length2 = abx * abx + aby * aby                     # as nearest_on_segment
    t = (min(1.0, max(0.0, ((tx - ax) * abx + (ty - ay) * aby) / length2)) if length2 > 0.0
         else 0.0)
    dx, dy = tx - (ax + t * abx), ty - (ay + t * aby)        # from the nearest point of S
    dn = math.hypot(dx, dy)
    if dn <= r_s:
        return (dx / dn, dy / dn, math.pi) if dn > 0.0 else (1.0, 0.0, math.pi)
    dcx, dcy = cx - tx, cy - ty
    dcn = math.hypot(dcx, dcy)
    ux, uy = dcx / dcn, dcy / dcn
    lo, hi = math.inf, -math.inf
    for px, py in ((ax, ay), (bx, by)):
        vx, vy = px - tx, py - ty
        phi = math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)
        alpha = math.asin(min(1.0, r_s / math.hypot(vx, vy)))
        lo, hi = min(lo, phi - alpha), max(hi, phi + alpha)
    mid = 0.5 * (lo + hi)
    cm, sm = math.cos(mid), math.sin(mid)
    return -(cm * ux - sm * uy), -(sm * ux + cm * uy), hi - lo


def nearest_on_segment(x: Sequence[float], a: Sequence[float], b: Sequence[float]) -> Vec:
    """The point of the segment [a, b] nearest to x (a when a = b)."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    length2 = abx * abx + aby * aby
    if length2 <= 0.0:
        return (float(a[0]), float(a[1]))
    t = min(1.0, max(0.0, ((x[0] - a[0]) * abx + (x[1] - a[1]) * aby) / length2))
    return (a[0] + t * abx, a[1] + t * aby)


def capsule_extra_margin(half_axis: Vec) -> float:
    """c0_i − c0 = L_i·max(0, cos 2φ_i) of R2 [m], h the half axis in the obstacle frame.

    L_i = |h| and φ_i is the angle between S_i and e2, so L_i·cos 2φ_i = (h2² − h1²)/|h|:
    L for a wall across the line to the target, 0 for |φ_i| ≥ 45° and for disks
    (:func:`extra_margin`, which the compiled :func:`capsule_extra_margins` shares).
    """
    return extra_margin(float(half_axis[0]), float(half_axis[1]))


@kernel
def extra_margin(h1: float, h2: float) -> float:
    """:func:`capsule_extra_margin` of the half axis (h1, h2) (compiled: two floats, not a
    tuple, so a call from Python is not typed field by field)."""
    length = math.hypot(h1, h2)
    return max(0.0, (h2 * h2 - h1 * h1) / length) if length > 0.0 else 0.0


def capsule_extra_margin_toward(centre: Sequence[float], half_axis: Sequence[float],
                                r_s: float, target: Sequence[float]) -> float:
    """c0_i − c0 of R2 for the capsule (centre, half axis, r_s = ρ_i + δ) with target x_t:
    :func:`capsule_extra_margin` of the half axis expressed in the capsule's frame
    (:func:`capsule_frame`) toward x_t; 0 for a disk."""
    if half_axis[0] == 0.0 and half_axis[1] == 0.0:
        return 0.0
    frame, _ = capsule_frame(centre, half_axis, r_s, target)
    c, s = frame.e1
    h1, h2 = float(half_axis[0]), float(half_axis[1])
    return capsule_extra_margin((c * h1 + s * h2, -s * h1 + c * h2))


@kernel
def capsule_figures(x: float, y: float, centres: np.ndarray, half_axes: np.ndarray,
                    radii: np.ndarray, delta: float, tx: float, ty: float) -> np.ndarray:
    """(2, n): :func:`surface_gaps` from (x, y) and :func:`capsule_extra_margins` toward
    (tx, ty), rows 0 and 1: what the automaton needs of a new obstacles object, in one call
    (each compiled call from Python costs more than these few capsules' arithmetic)."""
    out = np.empty((2, centres.shape[0]))
    out[0] = surface_gaps(x, y, centres, half_axes)
    out[1] = capsule_extra_margins(centres, half_axes, radii, delta, tx, ty)
    return out


@kernel
def capsule_extra_margins(centres: np.ndarray, half_axes: np.ndarray, radii: np.ndarray,
                          delta: float, tx: float, ty: float) -> np.ndarray:
    """:func:`capsule_extra_margin_toward` of every capsule (r_s = ρ_i + ``delta``, added
    here: a numpy sum of a few radii would cost more than the pass) toward the target
    (tx, ty), in one compiled pass: 0 for the disks."""
    out = np.zeros(centres.shape[0])
    for i in range(centres.shape[0]):
        hx, hy = half_axes[i, 0], half_axes[i, 1]
        if hx == 0.0 and hy == 0.0:
            continue
        c, s, _ = capsule_axis(centres[i, 0], centres[i, 1], hx, hy, radii[i] + delta, tx, ty)
        out[i] = extra_margin(c * hx + s * hy, -s * hx + c * hy)
    return out


def capsule_outline(centre: Sequence[float], half_axis: Sequence[float], radius: float,
                    n_arc: int = 16) -> np.ndarray:
    """Closed boundary polyline of the capsule [c − h, c + h] ⊕ radius·B̄ (a circle for h = 0),
    for markers and plots: a half circle about each end joined by the two offset sides."""
    cx, cy = float(centre[0]), float(centre[1])
    hx, hy = float(half_axis[0]), float(half_axis[1])
    axis = math.atan2(hy, hx) if hx or hy else 0.0
    arc = np.linspace(-0.5 * math.pi, 0.5 * math.pi, n_arc)
    ends = ((cx + hx, cy + hy, axis), (cx - hx, cy - hy, axis + math.pi))
    pts = [np.column_stack((x + radius * np.cos(a + arc), y + radius * np.sin(a + arc)))
           for x, y, a in ends]
    ring = np.vstack(pts)
    return np.vstack((ring, ring[:1]))
