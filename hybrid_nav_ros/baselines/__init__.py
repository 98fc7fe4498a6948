"""Baseline controllers of controller.md §6 behind the hybrid controller's tick interface.

Every baseline is a point-mass feedback ``u = f(x)`` (controller.md §6 heading) with the same goal
tolerance and the same direction-keeping saturation ``|u| ≤ v_max`` as
:class:`~..control.automaton.HybridController`, so :func:`~..sim.closed_loop.simulate`, the
nodes and the benchmark drive any of them through ``tick(x, obstacles, t) -> TickResult``:

=============  ===========================================================  =========
name           law                                                          section
=============  ===========================================================  =========
hybrid         the paper's hybrid automaton                                 §5
apf            Khatib's FIRAS potential field                               §6.1
vortex-fixed   potential field plus a fixed-sense vortex                    §6.2
vortex-cross   vortex circulating on the robot's side (discontinuous)       §6.2
cbf-qp         CBF quadratic-program safety filter, exact 2-D active set    §6.3
cbt-hybrid     Cheniouni–Berkane–Tayebi locally optimal avoidance           §6.4
=============  ===========================================================  =========

The bench constants (controller.md §6) are stated for the paper profile (b_o = 0.3 m). For another
profile every constant is rescaled by the length ratio ``b_o/0.3`` according to its unit
(a field in m scales by λ, k_rep in m⁴/s by λ⁴), which keeps the geometry of each field
similar; see :func:`scaled_constants`.

Baselines that choose a side per obstacle (vortex-cross: σ_i; cbt-hybrid: j) count how
often that choice flips while the obstacle stays in range in ``side_switches``: the
benchmark reports it in the place of the hybrid's q switches (controller.md §6.2, §6.4).

Capsule obstacles (walls, REAL_WORLD R2): APF, both vortex fields and the CBF-QP use the
distance to, and the outward normal at, the nearest point of each capsule's segment
(:func:`~.common.nearest_points`), which is exact for a capsule (the CBF's h = dist(x, S)² −
(ρ + δ)² is C¹ outside S). CBT-hybrid's tangent-cone construction exists only for balls: it
sees each capsule as the disk about the nearest point of its segment (an approximation).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from .apf import ApfController
from .cbf_qp import CbfQpController
from .cbt import CbtHybridController
from .vortex import VortexController
from ..control.automaton import HybridController
from ..control.params import ControllerParams
from ..errors import HybridNavError

ControllerFactory = Callable[[ControllerParams, Sequence[float]], Any]

#: Name → factory(params, target) for ``hybrid-nav run --controller NAME`` and the bench.
CONTROLLERS: dict[str, ControllerFactory] = {
    'hybrid': HybridController,
    'apf': ApfController,
    'vortex-fixed': lambda params, target: VortexController(params, target, cross=False),
    'vortex-cross': lambda params, target: VortexController(params, target, cross=True),
    'cbf-qp': CbfQpController,
    'cbt-hybrid': CbtHybridController,
}


def make_controller(name: str, params: ControllerParams, target: Sequence[float]) -> Any:
    """The controller registered as ``name``; HybridNavError lists the names if unknown."""
    if name not in CONTROLLERS:
        raise HybridNavError(f'unknown controller {name!r}, choose one of '
                             f'{", ".join(CONTROLLERS)}')
    return CONTROLLERS[name](params, target)
