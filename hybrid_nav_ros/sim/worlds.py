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
start and target outside every obstacle disk, every radius feasible for the parameters.
"""

from __future__ import annotations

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
    start = _point(data['start'], source, 'start')
    target = _point(data['target'], source, 'target')
    bo = _positive(data['obstacle_radius'], source, 'obstacle_radius')
    obstacles = _obstacles(data['obstacles'], bo, source)
    prof = profile_name or data.get('profile') or 'robot'
    file_overrides = data.get('parameters') or {}
    if not isinstance(file_overrides, dict):
        raise WorldError(source, 'parameters', 'expected a mapping of parameter: value')
    merged = {'obstacle_radius': bo, **file_overrides, **(overrides or {})}
    try:
        params = profile(prof, **merged)
    except HybridNavError as exc:
        raise WorldError(source, 'parameters', str(exc)) from None
    _check_layout(start, target, obstacles, source)
    _check_radii(obstacles, params, source)
    max_time = _positive(data.get('max_time_s', 60.0), source, 'max_time_s')
    return World(str(data.get('name') or default_name), start, target, obstacles, params, prof,
                 merged, str(data.get('description', '')), max_time, source)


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


def _obstacles(items: Any, bo: float, source: str) -> Obstacles:
    if not isinstance(items, list):
        raise WorldError(source, 'obstacles', 'expected a list')
    centres, radii = [], []
    for k, item in enumerate(items):
        name = f'obstacles[{k}]'
        if isinstance(item, dict):
            if 'centre' not in item:
                raise WorldError(source, f'{name}.centre', 'missing required key')
            centres.append(_point(item['centre'], source, f'{name}.centre'))
            radii.append(_positive(item.get('radius', bo), source, f'{name}.radius'))
        else:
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
