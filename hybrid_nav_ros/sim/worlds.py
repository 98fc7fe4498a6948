"""Worlds as data: a YAML file with start, target, obstacle disks and a parameter profile.

Format (keys; units are metres)::

    name: paper_1_single            # optional, defaults to the file stem
    description: free text          # optional
    profile: paper                  # optional parameter profile (default: robot)
    parameters: {k: 1.0}            # optional overrides of ControllerParams fields
    start: [0.3, 2.1]
    target: [3.2, 2.1]
    obstacle_radius: 0.3            # the paper's b_o, common to all obstacles
    obstacles:                      # centres, or mappings with their own radius
      - [1.0, 2.1]
      - {centre: [2.0, 1.95], radius: 0.25}
    max_time_s: 40                  # optional simulation horizon

The world's ``obstacle_radius`` becomes the controller's b_o unless ``parameters`` sets it.
Rules checked at load: keys present and numeric, obstacles pairwise disjoint (paper eq. 4),
start and target outside every obstacle disk, every radius feasible for the parameters; and
the input limits of :mod:`.world_limits` (file size, YAML without aliases and deep nesting,
text fields as strings, at most :data:`~.world_limits.MAX_OBSTACLES` obstacles, at most
:data:`~.world_limits.MAX_TICKS` control ticks in ``max_time_s``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import HybridNavError, WorldError
from ..control.geometry import Obstacles, Vec
from ..control.params import PROFILES, ControllerParams, profile
from .world_limits import (
    MAX_OBSTACLES, check_choice, check_count, check_horizon, check_keys, check_mapping,
    check_name, check_point, check_positive, check_scalar_parameter, check_text,
    safe_load_yaml)

REQUIRED_KEYS = ('start', 'target', 'obstacle_radius', 'obstacles')
OPTIONAL_KEYS = ('name', 'description', 'profile', 'parameters', 'max_time_s')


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

    @property
    def obstacle_radius(self) -> float:
        return self.params.obstacle_radius

    def with_params(self, params: ControllerParams) -> 'World':
        """Same geometry under other parameters (re-checks the radius rules)."""
        _check_radii(self.obstacles, params, self.source)
        check_horizon(self.max_time_s, params.control_rate_hz, 'max_time_s', self.source,
                      obstacles=len(self.obstacles))
        return World(self.name, self.start, self.target, self.obstacles, params, self.profile,
                     self.overrides, self.description, self.max_time_s, self.source)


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
    start = check_point(data['start'], 'start', source)
    target = check_point(data['target'], 'target', source)
    bo = check_positive(data['obstacle_radius'], 'obstacle_radius', source)
    obstacles = _obstacles(data['obstacles'], bo, source)
    prof = profile_name or _file_profile(data.get('profile'), source)
    file_overrides = _parameters(data.get('parameters'), source)
    merged = {'obstacle_radius': bo, **file_overrides, **(overrides or {})}
    try:
        params = profile(prof, **merged)
    except HybridNavError as exc:
        raise WorldError(source, 'parameters', str(exc)) from None
    _check_layout(start, target, obstacles, source)
    _check_radii(obstacles, params, source)
    max_time = check_positive(data.get('max_time_s', 60.0), 'max_time_s', source, math.inf)
    check_horizon(max_time, params.control_rate_hz, 'max_time_s', source,
                  obstacles=len(obstacles))
    name = _optional(data, 'name', check_name, source) or default_name
    description = _optional(data, 'description', check_text, source) or ''
    return World(name, start, target, obstacles, params, prof, merged, description, max_time,
                 source)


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


def _obstacles(items: Any, bo: float, source: str) -> Obstacles:
    check_count(items, 'obstacles', source, MAX_OBSTACLES)
    centres, radii = [], []
    for k, item in enumerate(items):
        name = f'obstacles[{k}]'
        if isinstance(item, dict):
            check_mapping(item, name, source)
            if 'centre' not in item:
                raise WorldError(source, f'{name}.centre', 'missing required key')
            centres.append(check_point(item['centre'], f'{name}.centre', source))
            radii.append(check_positive(item.get('radius', bo), f'{name}.radius', source))
        else:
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
