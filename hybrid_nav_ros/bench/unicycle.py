"""Suite 6: the differential-drive robot, both mappings, on the TurtleBot worlds.

The mappings are those of controller.md §7.

Rows come from :func:`hybrid_nav_ros.tools.unicycle_report.rows` (offline
``simulate_unicycle``): success, worst body clearance, time to goal and path length, without
noise (deterministic, one run) and with σ = 0.01 m measurement noise over the seeds.
"""

from __future__ import annotations

from ..tools.unicycle_report import TURTLEBOT_WORLDS, markdown, rows

NOISE_M = 0.01


def run_unicycle(seeds: int, quick: bool) -> list[dict]:
    """Rows for σ = 0 and σ = NOISE_M (quick: two worlds, two seeds)."""
    worlds = TURTLEBOT_WORLDS[:2] if quick else TURTLEBOT_WORLDS
    noisy_seeds = range(min(seeds, 2) if quick else seeds)
    table = []
    for sigma, seed_range in ((0.0, range(1)), (NOISE_M, noisy_seeds)):
        for row in rows(worlds, seeds=seed_range, noise=sigma):
            table.append({**row, 'noise_m': sigma})
    return table


def unicycle_section(table: list[dict]) -> list[str]:
    """Markdown of suite 6, one table per noise level."""
    lines = ['## Suite 6: differential drive (unicycle)', '',
             'TurtleBot 4 scale (`turtlebot` profile: v ≤ 0.28 m/s, ω ≤ 1.9 rad/s, robot radius '
             '0.18 m). *lookahead*: the hybrid steers the point p = (x, y) + l(cos θ, sin θ), '
             'l = 0.1 m, mapped exactly to (v, ω) with b_o inflated by l (controller.md §7a); '
             '*heading*: heading alignment (controller.md §7b). Body clearance = distance from '
             'the axle to each physical obstacle minus the robot radius, over every arc.', '']
    for sigma in sorted({row['noise_m'] for row in table}):
        lines += [f'Measurement noise σ = {sigma:g} m:', '',
                  markdown([r for r in table if r['noise_m'] == sigma]), '']
    return lines
