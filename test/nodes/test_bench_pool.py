"""The bench's worker pool is safe after rclpy/DDS threads exist (issue 11, item 7).

A fork-context worker forked after the ROS tests once sat on the task-queue lock forever
(``scripts/test`` hung); the pool now never forks this process.
"""

from __future__ import annotations

import pytest

from hybrid_nav_ros.bench.runner import RunSpec, pool_context, run_many

pytestmark = pytest.mark.ros


def test_pool_never_forks_and_runs_with_dds_threads_alive(ros):
    assert pool_context().get_start_method() in ('forkserver', 'spawn')
    ros.node('busy_dds_participant')              # DDS threads in this process
    specs = [RunSpec('paper_1_single', 'hybrid', seed=k) for k in range(4)]
    records = run_many(specs, 'pool', workers=2)
    assert [r.seed for r in records] == [0, 1, 2, 3] and all(r.reached for r in records)
