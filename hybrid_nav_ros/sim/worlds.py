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
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from ..errors import HybridNavError, WorldError
from ..control.geometry import Obstacles, Vec
from ..control.params import ControllerParams, profile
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
    if p.exists():
        return p
    candidate = default_worlds_dir() / (p.name if p.suffix else p.name + '.yaml')
    if candidate.exists():
        return candidate
    raise WorldError(str(name_or_path), 'path', 'no such file, and no shipped world of that '
                     f'name in {default_worlds_dir()}')


def load_world(path: str | os.PathLike, profile_name: str | None = None,
               overrides: Mapping[str, Any] | None = None) -> World:
    """Read and validate a world file; ``profile_name``/``overrides`` beat the file's."""
    path = resolve_world_path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise WorldError(str(path), 'file', f'cannot read YAML: {exc}') from None
    return world_from_dict(data, str(path), profile_name, overrides, default_name=path.stem)


def world_from_dict(data: Any, source: str = '<memory>', profile_name: str | None = None,
                    overrides: Mapping[str, Any] | None = None,
                    default_name: str = 'world') -> World:
    """Validate a parsed world mapping (see the module docstring for the format)."""
    if not isinstance(data, dict):
        raise WorldError(source, 'file', 'expected a mapping at the top level')
    for key in REQUIRED_KEYS:
        if key not in data:
            raise WorldError(source, key, 'missing required key')
    unknown = set(data) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS)
    if unknown:
        raise WorldError(source, sorted(unknown)[0], 'unknown key')
    _check_obstacle_keys(data, source)
    start = _point(data['start'], source, 'start')
    target = _point(data['target'], source, 'target')
    has_bo = 'obstacle_radius' in data
    bo = _positive(data['obstacle_radius'], source, 'obstacle_radius') if has_bo else None
    obstacles = _obstacles(data['obstacles'], bo, source) if 'obstacles' in data \
        else Obstacles()
    shapes = _shapes(data.get('shapes', []), source)
    prof = profile_name or data.get('profile') or 'robot'
    file_overrides = data.get('parameters') or {}
    if not isinstance(file_overrides, dict):
        raise WorldError(source, 'parameters', 'expected a mapping of parameter: value')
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
    max_time = _positive(data.get('max_time_s', 60.0), source, 'max_time_s')
    return World(str(data.get('name') or default_name), start, target, inflated, params, prof,
                 merged, str(data.get('description', '')), max_time, source,
                 disks + shapes, len(disks))


def _point(value: Any, source: str, name: str) -> Vec:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(_is_number(v) for v in value)):
        raise WorldError(source, name, f'expected [x, y] with two finite numbers, got {value!r}')
    return (float(value[0]), float(value[1]))


def _positive(value: Any, source: str, name: str) -> float:
    if not _is_number(value) or not float(value) > 0.0:
        raise WorldError(source, name, f'expected a finite number > 0, got {value!r}')
    return float(value)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _obstacles(items: Any, bo: float | None, source: str) -> Obstacles:
    if not isinstance(items, list):
        raise WorldError(source, 'obstacles', 'expected a list')
    centres, radii = [], []
    for k, item in enumerate(items):
        name = f'obstacles[{k}]'
        if isinstance(item, dict):
            if 'centre' not in item:
                raise WorldError(source, f'{name}.centre', 'missing required key')
            centres.append(_point(item['centre'], source, f'{name}.centre'))
            if 'radius' not in item and bo is None:
                raise WorldError(source, f'{name}.radius', 'missing required key (no '
                                 'obstacle_radius to default to)')
            radii.append(_positive(item.get('radius', bo), source, f'{name}.radius'))
        else:
            if bo is None:
                raise WorldError(source, 'obstacle_radius', f'missing required key ({name} is '
                                 'a bare centre, whose radius b_o it gives)')
            centres.append(_point(item, source, name))
            radii.append(bo)
    return Obstacles(np.array(centres).reshape(-1, 2), np.array(radii))


def _check_layout(start: Vec, target: Vec, obs: Obstacles, source: str) -> None:
    """Start and target outside every disk; disks pairwise disjoint (paper eq. 4)."""
    for k, (c, r) in enumerate(zip(obs.centres, obs.radii)):
        for name, p in (('start', start), ('target', target)):
            if math.hypot(p[0] - c[0], p[1] - c[1]) <= r:
                raise WorldError(source, name, f'lies inside obstacles[{k}] (centre '
                                 f'{tuple(c)}, radius {r:g})')
        for j in range(k):
            gap = math.hypot(*(c - obs.centres[j])) - r - obs.radii[j]
            if gap <= 0.0:
                raise WorldError(source, f'obstacles[{k}]', f'overlaps obstacles[{j}] '
                                 f'(disks intersect by {-gap:.3g} m; paper eq. 4)')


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
    if not isinstance(items, list):
        raise WorldError(source, 'shapes', 'expected a list')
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
            return Polygon(tuple(_point(v, source, f'{where}[{i}]')
                                 for i, v in enumerate(spec)))
        if not isinstance(spec, dict):
            raise WorldError(source, where, 'expected a mapping')
        if kind == 'circle':
            _keys(spec, ('centre', 'radius'), (), source, where)
            return Circle(_point(spec['centre'], source, f'{where}.centre'),
                          _positive(spec['radius'], source, f'{where}.radius'))
        if kind == 'segment':
            _keys(spec, ('a', 'b'), (), source, where)
            return Segment(_point(spec['a'], source, f'{where}.a'),
                           _point(spec['b'], source, f'{where}.b'))
        return _moving_circle(spec, source, where)
    except WorldError:
        raise
    except HybridNavError as exc:
        raise WorldError(source, where, str(exc)) from None


def _moving_circle(spec: Mapping[str, Any], source: str, where: str) -> MovingCircle:
    radius = _positive(spec.get('radius'), source, f'{where}.radius')
    if 'velocity' in spec:
        _keys(spec, ('radius', 'centre', 'velocity'), (), source, where)
        return MovingCircle(radius, (_point(spec['centre'], source, f'{where}.centre'),),
                            velocity=_point(spec['velocity'], source, f'{where}.velocity'))
    _keys(spec, ('radius', 'waypoints', 'speed'), ('loop',), source, where)
    points = spec['waypoints']
    if not isinstance(points, list):
        raise WorldError(source, f'{where}.waypoints', 'expected a list of [x, y]')
    loop = spec.get('loop', False)
    if not isinstance(loop, bool):
        raise WorldError(source, f'{where}.loop', f'expected true or false, got {loop!r}')
    return MovingCircle(radius, tuple(_point(p, source, f'{where}.waypoints[{i}]')
                                      for i, p in enumerate(points)),
                        _positive(spec['speed'], source, f'{where}.speed'), loop)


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
