"""Property-based checks (hypothesis): guarantees under A1/A2 (controller.md §2); finite output."""

import math

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hybrid_nav_ros.control.automaton import HybridController, HybridState
from hybrid_nav_ros.control.geometry import Obstacles
from hybrid_nav_ros.control.params import ControllerParams
from hybrid_nav_ros.sim.closed_loop import simulate
from hybrid_nav_ros.sim.worlds import world_from_dict

P = ControllerParams()                                   # robot profile
BO, C0 = P.obstacle_radius, P.c0
RHO = 2 * (BO + C0) + 0.05                               # A2: ρ > 2(b_o + c0)


@st.composite
def a1_a2_worlds(draw):
    """Start at the origin, target 3–8 m away, 1–3 obstacles near the path, A1 and A2 hold."""
    heading = draw(st.floats(-math.pi, math.pi))
    dist = draw(st.floats(3.0, 8.0))
    target = (dist * math.cos(heading), dist * math.sin(heading))
    centres = []
    for _ in range(draw(st.integers(1, 3))):
        s = draw(st.floats(0.15, 0.85))
        offset = draw(st.floats(-1.0, 1.0))
        c = (s * target[0] - offset * math.sin(heading),
             s * target[1] + offset * math.cos(heading))
        if all(math.dist(c, o) >= RHO for o in centres):
            centres.append(c)
    assume(all(math.dist(c, target) > BO + C0 + P.epsilon + 0.05 for c in centres))   # A1
    assume(all(math.dist(c, (0, 0)) > BO + C0 + 0.05 for c in centres))
    return world_from_dict({'start': [0.0, 0.0], 'target': list(target), 'obstacle_radius': BO,
                            'obstacles': [list(c) for c in centres], 'max_time_s': 90.0})


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(a1_a2_worlds())
def test_a1_a2_worlds_are_always_reached_without_collision(world):
    res = simulate(world)
    assert res.reached, res.summary()
    assert not res.collided and res.min_clearance_m > 0.0
    assert res.jumps['D1b'] == 0                         # A2: never two detected at once


finite = st.floats(-1e6, 1e6, allow_nan=False)
near = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=400, deadline=None)
@given(x=st.tuples(near, near), target=st.tuples(finite, finite),
       centres=st.lists(st.tuples(near, near), max_size=4),
       radius=st.floats(0.05, 1.0), q=st.sampled_from([1, 2]), p=st.integers(0, 2),
       c=st.floats(P.c_min, P.c0), ell=st.tuples(near, near), far=st.booleans())
def test_command_is_finite_and_saturated_for_any_finite_input(x, target, centres, radius, q, p,
                                                              c, ell, far):
    """Whatever the (finite) measurement and internal state, |u| ≤ v_max and u is finite."""
    scale = 1e5 if far else 1.0
    obs = Obstacles.from_points([(a * scale, b * scale) for a, b in centres], radius)
    ctl = HybridController(P, target)
    ell_id = obs.ids[0] if (obs.ids and p) else None
    ctl.state = HybridState(q=q, p=p, c=c, ell_id=ell_id,
                            ell=tuple(obs.centres[0]) if ell_id is not None else ell,
                            ell_radius=radius)
    for _ in range(3):                                   # a few ticks from the same x
        res = ctl.tick((x[0] * scale, x[1] * scale), obs)
        assert all(math.isfinite(v) for v in res.u)
        assert math.hypot(*res.u) <= P.v_max * (1 + 1e-12)
        assert len(res.events) <= P.max_jumps_per_tick
    assert np.isfinite(res.state.c) and P.c_min <= res.state.c <= P.c0
