"""Worlds as data: a YAML file with start, target, physical shapes and a parameter profile.

Format (keys; units are metres, seconds, m/s)::

    name: tb_mixed_radii            # optional, defaults to the file stem
    description: free text          # optional
    profile: turtlebot              # optional parameter profile (default: robot)
    parameters: {safety_margin: 0.08}   # optional overrides of ControllerParams fields
    start: [0.0, 0.0]
    target: [6.0, 0.0]
    shapes:                         # physical shapes, as a lidar sees them
      - circle: {centre: [2.0, 0.3], radius: 0.1}        # a table leg
      - segment: {a: [3.0, -1.0], b: [3.0, 1.0]}         # a wall (thickness 0)
      - polygon: [[4, -0.5], [4.6, -0.5], [4.6, 0.1], [4, 0.1]]   # a convex box
      - moving_circle: {radius: 0.25, waypoints: [[3, -2], [3, 2]], speed: 0.5, loop: false}
      - moving_circle: {radius: 0.25, centre: [3, -2], velocity: [0.0, 0.3]}
    obstacle_radius: 0.3            # old disk format: the paper's b_o of every obstacle
    obstacles:                      # old disk format: centres, or mappings with a radius
      - [1.0, 2.1]
      - {centre: [2.0, 1.95], radius: 0.25}
    max_time_s: 40                  # optional simulation horizon

Radii are stated once (REAL_WORLD R1). The robot's body radius and margin are the
ControllerParams fields ``robot_radius`` and ``safety_margin`` (from the profile, or the
world's ``parameters``); their sum ρ is the inflation, and every b_o,i is derived from it:
a circle of physical radius r becomes the controller's disk b_o = r + ρ, a wall the capsule
of radius ρ, a polygon one capsule of radius ρ per edge (:mod:`.shapes`). A moving circle
starts at its first waypoint (or ``centre``) at t = 0; with waypoints it runs along them at
``speed``, around the closed loop if ``loop`` is true, else back and forth.

Old disk worlds keep loading: their ``obstacle_radius`` (or an obstacle's own ``radius``) is
b_o, the inflated radius, as before; the physical disk the sensor sees has r = b_o − ρ, and a
world whose b_o is not larger than ρ is rejected naming the field (a point robot, ρ = 0 as in
the ``paper`` profile, sees disks of radius b_o). ``World.obstacles`` are exactly the old
disks of radius b_o (ground-truth controllers give the same runs as before), followed by the
inflated capsules of ``shapes``; ``World.shapes`` are the physical shapes (old disks first);
``World.obstacles_at(t)`` and ``World.shapes_at(t)`` move the moving circles. The world's
``obstacle_radius`` becomes the controller's b_o unless ``parameters`` sets it.

Rules checked at load: keys present and numeric; ``obstacles`` (with ``obstacle_radius``) or
``shapes`` or both; old disks pairwise disjoint (paper eq. 4), feasible for the parameters
and larger than ρ; start and target outside every old disk and farther than ρ from every
shape at t = 0. Shape worlds are not required to be separated or feasible for the wedge
construction: walls meet at room corners, and a wide obstacle is the controller's to report.
And the input limits of :mod:`.world_limits` (file size, YAML without aliases and deep
nesting, text fields as strings, at most :data:`~.world_limits.MAX_OBSTACLES` obstacles and
shapes, at most :data:`~.world_limits.MAX_TICKS` control ticks in ``max_time_s``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import HybridNavError, WorldError
from ..control.geometry import Obstacles, Vec
from ..control.params import PROFILES, ControllerParams, profile
from .world_limits import (MAX_OBSTACLES, check_choice, check_count, check_horizon, check_keys,
                           check_mapping, check_name, check_point, check_positive,
                           check_scalar_parameter, check_text, safe_load_yaml)
from .shapes import Circle, MovingCircle, Polygon, Scene, Segment, Shape, ShapeSet

REQUIRED_KEYS = ('start', 'target')
OPTIONAL_KEYS = ('name', 'description', 'profile', 'parameters', 'max_time_s',
                 'obstacle_radius', 'obstacles', 'shapes')
#: Keys of one entry of ``shapes`` (each entry is a mapping with exactly one of them).
SHAPE_KINDS = ('circle', 'segment', 'polygon', 'moving_circle')


@dataclass(frozen=True)
class World:
    """A validated world: geometry, and the parameters it asks for."""

    name: str
    start: Vec
    target: Vec
    obstacles: Obstacles
    params: ControllerParams
    profile: str = 'robot'
    overrides: Mapping[str, Any] = field(default_factory=dict)
    description: str = ''
    max_time_s: float = 60.0
    source: str = '<memory>'
    #: Physical shapes; None derives them from ``obstacles`` (disks of radius b_o − ρ).
    shapes: tuple[Shape, ...] | None = None
    #: How many leading shapes/obstacles came from the old disk format (None: all of them).
    disk_count: int | None = None

    def __post_init__(self) -> None:
        if self.shapes is None:
            object.__setattr__(self, 'shapes', physical_disks(self.obstacles, self.params,
                                                              self.source))
        object.__setattr__(self, 'shapes', tuple(self.shapes))
        object.__setattr__(self, '_scene', Scene(self.shapes))

    @property
    def obstacle_radius(self) -> float:
        return self.params.obstacle_radius

    @property
    def inflation(self) -> float:
        """ρ = robot_radius + safety_margin of the world's parameters."""
        return self.params.inflation

    @property
    def scene(self) -> Scene:
        """The physical shapes as a :class:`~.shapes.Scene` (moving ones at any time)."""
        return self._scene

    @property
    def is_disk_world(self) -> bool:
        """True for a world of old-format disks only (the paper's separated disks of b_o)."""
        return self.disk_count is None or self.disk_count == len(self.shapes)

    @property
    def is_static(self) -> bool:
        """True when no shape moves."""
        return self._scene.is_static

    def shapes_at(self, t: float) -> ShapeSet:
        """The physical shapes at time t [s] (what the range sensor casts)."""
        return self._scene.at(t)

    def obstacles_at(self, t: float) -> Obstacles:
        """The inflated obstacles at time t: :attr:`obstacles` itself when nothing moves."""
        if self.is_static:
            return self.obstacles
        return self._scene.inflated_obstacles_at(t, self.inflation)

    def with_params(self, params: ControllerParams) -> 'World':
        """Same geometry under other parameters (re-checks the radius rules of old disks)."""
        _check_radii(Obstacles(self.obstacles.centres[:self.disk_count],
                               self.obstacles.radii[:self.disk_count]), params, self.source)
        check_horizon(self.max_time_s, params.control_rate_hz, 'max_time_s', self.source,
                      obstacles=len(self.obstacles))
        return dataclasses.replace(self, params=params)


def default_worlds_dir() -> Path:
    """``config/worlds`` of the installed package share, else of the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        shared = Path(get_package_share_directory('hybrid_nav_ros')) / 'config' / 'worlds'
        if shared.is_dir():
            return shared
    except (ImportError, LookupError, KeyError, ValueError, OSError):
        pass
    return Path(__file__).resolve().parents[2] / 'config' / 'worlds'


def resolve_world_path(name_or_path: str | os.PathLike) -> Path:
    """A path as given, or a shipped world by name (``paper_1_single``)."""
    p = Path(name_or_path)
    candidate = default_worlds_dir() / (p.name if p.suffix else p.name + '.yaml')
    for option in (p, candidate):
        try:
            if option.exists():
                return option
        except (OSError, ValueError):       # name too long, NUL byte: no such file
            pass
    raise WorldError(str(name_or_path), 'path', 'no such file, and no shipped world of that '
                     f'name in {default_worlds_dir()}')


def load_world(path: str | os.PathLike, profile_name: str | None = None,
               overrides: Mapping[str, Any] | None = None) -> World:
    """Read and validate a world file; ``profile_name``/``overrides`` beat the file's."""
    path = resolve_world_path(path)
    data = safe_load_yaml(path)
    return world_from_dict(data, str(path), profile_name, overrides, default_name=path.stem)


def world_from_dict(data: Any, source: str = '<memory>', profile_name: str | None = None,
                    overrides: Mapping[str, Any] | None = None,
                    default_name: str = 'world') -> World:
    """Validate a parsed world mapping (see the module docstring for the format)."""
    if not isinstance(data, dict):
        raise WorldError(source, 'file', 'expected a mapping at the top level')
    check_mapping(data, 'file', source)
    check_keys(data, REQUIRED_KEYS, OPTIONAL_KEYS, source)
    _check_obstacle_keys(data, source)
    start = check_point(data['start'], 'start', source)
    target = check_point(data['target'], 'target', source)
    has_bo = 'obstacle_radius' in data
    bo = check_positive(data['obstacle_radius'], 'obstacle_radius', source) if has_bo else None
    obstacles = _obstacles(data['obstacles'], bo, source) if 'obstacles' in data \
        else Obstacles()
    shapes = _shapes(data.get('shapes', []), source)
    prof = profile_name or _file_profile(data.get('profile'), source)
    file_overrides = _parameters(data.get('parameters'), source)
    merged = {**({'obstacle_radius': bo} if has_bo else {}), **file_overrides,
              **(overrides or {})}
    try:
        params = profile(prof, **merged)
    except HybridNavError as exc:
        raise WorldError(source, 'parameters', str(exc)) from None
    _check_layout(start, target, obstacles, source)
    _check_radii(obstacles, params, source)
    disks = physical_disks(obstacles, params, source)
    _check_shape_layout(start, target, shapes, params.inflation, source)
    grown = Scene(shapes).inflated_obstacles_at(0.0, params.inflation, len(obstacles))
    inflated = _join(obstacles, grown)
    max_time = check_positive(data.get('max_time_s', 60.0), 'max_time_s', source, math.inf)
    check_horizon(max_time, params.control_rate_hz, 'max_time_s', source,
                  obstacles=len(inflated))
    name = _optional(data, 'name', check_name, source) or default_name
    description = _optional(data, 'description', check_text, source) or ''
    return World(name, start, target, inflated, params, prof, merged, description, max_time,
                 source, disks + shapes, len(disks))


def _optional(data: Mapping[str, Any], key: str, check: Any, *args: Any) -> Any:
    """``check(data[key], key, *args)`` when the key is present and not null, else None."""
    value = data.get(key)
    return None if value is None else check(value, key, *args)


def _file_profile(value: Any, source: str) -> str:
    """The file's ``profile`` (default ``robot``); one of the known profiles."""
    if value is None:
        return 'robot'
    return check_choice(value, 'profile', source, choices=PROFILES)


def _parameters(value: Any, source: str) -> dict[str, float | bool]:
    """The file's ``parameters``: string keys, numeric (or bool) values."""
    if value is None:
        return {}
    items = check_mapping(value, 'parameters', source)
    return {k: check_scalar_parameter(v, f'parameters.{k}', source) for k, v in items.items()}


def _obstacles(items: Any, bo: float | None, source: str) -> Obstacles:
    check_count(items, 'obstacles', source, MAX_OBSTACLES)
    centres, radii = [], []
    for k, item in enumerate(items):
        name = f'obstacles[{k}]'
        if isinstance(item, dict):
            check_mapping(item, name, source)
            if 'centre' not in item:
                raise WorldError(source, f'{name}.centre', 'missing required key')
            centres.append(check_point(item['centre'], f'{name}.centre', source))
            if 'radius' not in item and bo is None:
                raise WorldError(source, f'{name}.radius', 'missing required key (no '
                                 'obstacle_radius to default to)')
            radii.append(check_positive(item.get('radius', bo), f'{name}.radius', source))
        else:
            if bo is None:
                raise WorldError(source, 'obstacle_radius', f'missing required key ({name} is '
                                 'a bare centre, whose radius b_o it gives)')
            centres.append(check_point(item, name, source))
            radii.append(bo)
    return Obstacles(np.array(centres, dtype=float).reshape(-1, 2), np.array(radii, dtype=float))


def _check_layout(start: Vec, target: Vec, obs: Obstacles, source: str) -> None:
    """Start and target outside every disk; disks pairwise disjoint (paper eq. 4)."""
    centres, radii = obs.centres, obs.radii
    for name, p in (('start', start), ('target', target)):
        inside = np.flatnonzero(np.hypot(*(centres - np.asarray(p)).T) <= radii)
        if inside.size:
            k = int(inside[0])
            raise WorldError(source, name, f'lies inside obstacles[{k}] (centre '
                             f'{tuple(centres[k])}, radius {radii[k]:g})')
    pair = first_overlap(centres, radii)
    if pair is not None:
        k, j = pair
        gap = float(np.hypot(*(centres[k] - centres[j]))) - radii[k] - radii[j]
        raise WorldError(source, f'obstacles[{k}]', f'overlaps obstacles[{j}] '
                         f'(disks intersect by {-gap:.3g} m; paper eq. 4)')


def first_overlap(centres: np.ndarray, radii: np.ndarray, block: int = 256
                  ) -> tuple[int, int] | None:
    """The first (k, j), j < k, in row order, of disks with |c_k − c_j| ≤ r_k + r_j.

    Vectorised over blocks of rows of the lower triangle (squared distances, no square
    root): with n ≤ MAX_OBSTACLES that is at most 2·10⁶ pairs in arrays of a few MB, where
    the Python double loop it replaces took seconds.
    """
    x, y = centres[:, 0], centres[:, 1]
    for lo in range(0, len(radii), block):
        hi = min(lo + block, len(radii))
        dx = x[lo:hi, None] - x[None, :hi]
        dy = y[lo:hi, None] - y[None, :hi]
        reach = radii[lo:hi, None] + radii[None, :hi]
        hit = (dx * dx + dy * dy <= reach * reach) & np.tri(hi - lo, hi, lo - 1, dtype=bool)
        if hit.any():
            i, j = np.argwhere(hit)[0]
            return lo + int(i), int(j)
    return None


def _check_radii(obs: Obstacles, params: ControllerParams, source: str) -> None:
    for k, r in enumerate(obs.radii):
        try:
            params.check_obstacle_radius(float(r), f'obstacles[{k}].radius')
        except HybridNavError as exc:
            raise WorldError(source, f'obstacles[{k}].radius', str(exc)) from None


# -- physical shapes (REAL_WORLD R1) --------------------------------------------------------------
def _check_obstacle_keys(data: Mapping[str, Any], source: str) -> None:
    """A world lists old disks (``obstacles``), physical ``shapes``, or both."""
    if 'obstacles' not in data and 'shapes' not in data:
        raise WorldError(source, 'obstacles', 'missing required key: a world needs obstacles '
                         '(with obstacle_radius) or shapes, or both')


def physical_disks(obstacles: Obstacles, params: ControllerParams,
                   source: str = '<memory>') -> tuple[Circle, ...]:
    """The physical circles of old disks: r_i = b_o,i − ρ (ρ = robot_radius + safety_margin).

    Raises :class:`WorldError` naming the radius field when some b_o,i ≤ ρ (no physical
    obstacle is left: the world was not made for this robot), and for capsules, which have
    no physical form here (give them as ``shapes``).
    """
    rho = params.inflation
    out = []
    for k, (centre, bo) in enumerate(zip(obstacles.centres, obstacles.radii)):
        if np.any(obstacles.half_axes[k]):
            raise WorldError(source, f'obstacles[{k}]', 'a capsule has no physical shape; '
                             'give walls as shapes (segment, polygon)')
        if not bo - rho > 0.0:
            field_name = (f'obstacles[{k}].radius'
                          if bo != params.obstacle_radius else 'obstacle_radius')
            raise WorldError(source, field_name, f'b_o = {bo:g} is not larger than rho = '
                             f'robot_radius + safety_margin = {params.robot_radius:g} + '
                             f'{params.safety_margin:g}: no physical obstacle radius b_o - rho '
                             '> 0 is left (lower the margin, or state the world as shapes)')
        out.append(Circle((float(centre[0]), float(centre[1])), float(bo - rho)))
    return tuple(out)


def _shapes(items: Any, source: str) -> tuple[Shape, ...]:
    check_count(items, 'shapes', source, MAX_OBSTACLES)
    return tuple(_shape(item, source, f'shapes[{k}]') for k, item in enumerate(items))


def _shape(item: Any, source: str, name: str) -> Shape:
    """One entry of ``shapes``: a mapping with exactly one of :data:`SHAPE_KINDS`."""
    if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in SHAPE_KINDS:
        raise WorldError(source, name, f'expected a mapping with one key, one of '
                         f'{", ".join(SHAPE_KINDS)}; got {item!r}')
    kind, spec = next(iter(item.items()))
    where = f'{name}.{kind}'
    try:
        if kind == 'polygon':
            if not isinstance(spec, list):
                raise WorldError(source, where, 'expected a list of [x, y] vertices')
            return Polygon(tuple(check_point(v, f'{where}[{i}]', source)
                                 for i, v in enumerate(spec)))
        if not isinstance(spec, dict):
            raise WorldError(source, where, 'expected a mapping')
        if kind == 'circle':
            _keys(spec, ('centre', 'radius'), (), source, where)
            return Circle(check_point(spec['centre'], f'{where}.centre', source),
                          check_positive(spec['radius'], f'{where}.radius', source))
        if kind == 'segment':
            _keys(spec, ('a', 'b'), (), source, where)
            return Segment(check_point(spec['a'], f'{where}.a', source),
                           check_point(spec['b'], f'{where}.b', source))
        return _moving_circle(spec, source, where)
    except WorldError:
        raise
    except HybridNavError as exc:
        raise WorldError(source, where, str(exc)) from None


def _moving_circle(spec: Mapping[str, Any], source: str, where: str) -> MovingCircle:
    radius = check_positive(spec.get('radius'), f'{where}.radius', source)
    if 'velocity' in spec:
        _keys(spec, ('radius', 'centre', 'velocity'), (), source, where)
        return MovingCircle(radius, (check_point(spec['centre'], f'{where}.centre', source),),
                            velocity=check_point(spec['velocity'], f'{where}.velocity', source))
    _keys(spec, ('radius', 'waypoints', 'speed'), ('loop',), source, where)
    points = spec['waypoints']
    if not isinstance(points, list):
        raise WorldError(source, f'{where}.waypoints', 'expected a list of [x, y]')
    loop = spec.get('loop', False)
    if not isinstance(loop, bool):
        raise WorldError(source, f'{where}.loop', f'expected true or false, got {loop!r}')
    return MovingCircle(radius, tuple(check_point(p, f'{where}.waypoints[{i}]', source)
                                      for i, p in enumerate(points)),
                        check_positive(spec['speed'], f'{where}.speed', source), loop)


def _keys(spec: Mapping[str, Any], required: tuple[str, ...], optional: tuple[str, ...],
          source: str, where: str) -> None:
    for key in required:
        if key not in spec:
            raise WorldError(source, f'{where}.{key}', 'missing required key')
    unknown = set(spec) - set(required) - set(optional)
    if unknown:
        raise WorldError(source, f'{where}.{sorted(unknown)[0]}', 'unknown key')


def _check_shape_layout(start: Vec, target: Vec, shapes: tuple[Shape, ...], rho: float,
                        source: str) -> None:
    """Start and target farther than ρ from every physical shape at t = 0."""
    frozen = Scene(shapes).at(0.0)
    for name, p in (('start', start), ('target', target)):
        gaps = frozen.physical_distances(p)
        if len(gaps) and gaps.min() <= rho:
            k = int(gaps.argmin())
            raise WorldError(source, name, f'lies within rho = {rho:g} of shapes[{k}] '
                             f'(physical distance {gaps[k]:.3g} m): inside its inflated shape')


def _join(first: Obstacles, second: Obstacles) -> Obstacles:
    """Concatenation of two obstacle sets (ids kept; the caller keeps them distinct)."""
    if not len(second):
        return first
    if not len(first):
        return second
    return Obstacles(np.vstack([first.centres, second.centres]),
                     np.concatenate([first.radii, second.radii]), first.ids + second.ids,
                     np.vstack([first.half_axes, second.half_axes]))
