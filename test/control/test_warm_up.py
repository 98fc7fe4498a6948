"""The kernel warm-up a node runs before it subscribes covers the types of real calls.

numba compiles a kernel once per argument type signature; a real scan whose arrays differ in
type or layout from the warm-up's (int32 indices, a non-contiguous view) would compile again
on the robot's first scan, seconds of no command. After the warm-up, closed-loop runs through
the fake lidar (holonomic and unicycle, disks, walls and boxes) must add no signature.
"""

from __future__ import annotations

import numba

from hybrid_nav_ros.control import gate, geometry, merging, moving, pipeline
from hybrid_nav_ros.control.pipeline import warm_up_kernels
from hybrid_nav_ros.control.unicycle_mapping import UnicycleParams
from hybrid_nav_ros.perception import lidar_fit, tracker
from hybrid_nav_ros.sim.scan_loop import ScanLoopSettings, run_scan_loop
from hybrid_nav_ros.sim.worlds import load_world


def _signatures() -> dict[str, tuple]:
    """Compiled signatures of every kernel of the scan step, by name."""
    return {f'{module.__name__}.{name}': tuple(kernel.signatures)
            for module in (gate, lidar_fit, geometry, merging, moving, pipeline, tracker)
            for name, kernel in vars(module).items()
            if isinstance(kernel, numba.core.registry.CPUDispatcher)}


#: The kernels the pipeline calls from Python (the others are called by these only).
ENTRY_POINTS = {f'hybrid_nav_ros.{name}' for name in (
    'control.gate.line_contact_distance', 'control.gate.arc_contact_distance',
    'control.gate.recedes', 'control.gate.least_distance',
    'control.moving.return_velocities', 'control.gate._sweep', 'perception.lidar_fit.perceive',
    'perception.lidar_fit.beam_counts', 'perception.tracker._update_tracks',
    'control.geometry.overlapping_pairs', 'control.geometry.surface_gaps',
    'control.geometry.segment_clear', 'control.geometry.capsule_figures',
    'control.geometry.capsule_axis', 'control.geometry.extra_margin',
    'control.merging._merged', 'control.merging._nearest_members',
    'control.moving._grown_radii', 'control.pipeline._to_base')}


def test_real_scans_and_commands_compile_nothing_after_the_warm_up():
    warm_up_kernels()
    warmed = _signatures()
    assert ENTRY_POINTS <= set(warmed)
    assert all(warmed[name] for name in ENTRY_POINTS), [n for n in ENTRY_POINTS if not warmed[n]]
    short = ScanLoopSettings(max_time_s=4.0)
    run_scan_loop(load_world('tb_corridor_box'), seed=0, settings=short)
    run_scan_loop(load_world('tb_person_crossing_05'), robot=UnicycleParams(), seed=0,
                  settings=short)
    assert _signatures() == warmed
