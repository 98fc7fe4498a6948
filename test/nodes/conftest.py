"""Shared fixtures for in-process ROS node tests (controller.md §8.10).

* ``ros``: a :class:`RosHarness` with an isolated rclpy ``Context`` and a
  ``SingleThreadedExecutor`` per test; every node made through it is destroyed afterwards.
* :func:`spin_until`: spin an executor until a predicate holds (generous wall timeout).
* :class:`SimClock`: publishes ``/clock`` from the test so nodes running with
  ``use_sim_time`` see exactly the times the test chooses; timers then fire only when the test
  advances the clock, which makes node tests deterministic on a loaded machine.

Other node tests import the helpers: ``from test.nodes.conftest import SimClock, spin_until``.
"""

from __future__ import annotations

import time
from typing import Callable, Iterator

import pytest
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

#: Wall-clock budget for anything a test waits on; large because the machine is shared.
WAIT_S = 10.0


def spin_until(executor: SingleThreadedExecutor, predicate: Callable[[], bool],
               timeout: float = WAIT_S) -> bool:
    """Spin ``executor`` until ``predicate()`` is true or ``timeout`` s of wall time pass."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def sim_time_override() -> Parameter:
    """The ``use_sim_time:=true`` override for nodes driven by :class:`SimClock`."""
    return Parameter('use_sim_time', value=True)


class RosHarness:
    """One isolated ROS context, its executor, and the nodes a test created in it."""

    def __init__(self, domain_id: int | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self._nodes: list[Node] = []

    def add(self, node: Node) -> Node:
        """Spin ``node`` on this executor and destroy it at teardown."""
        self.executor.add_node(node)
        self._nodes.append(node)
        return node

    def node(self, name: str, **kwargs) -> Node:
        """A plain helper node (probe, publisher) in this context."""
        return self.add(Node(name, context=self.context, **kwargs))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = WAIT_S) -> bool:
        """:func:`spin_until` on this executor."""
        return spin_until(self.executor, predicate, timeout)

    def spin_for(self, wall_s: float) -> None:
        """Spin for ``wall_s`` seconds of wall time (only to let messages drain)."""
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Destroy every node, then the executor and the context."""
        for node in self._nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    """A fresh :class:`RosHarness` per test."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.close()


class SimClock:
    """Test-driven ``/clock``: :meth:`set` publishes a time and waits until nodes see it."""

    def __init__(self, harness: RosHarness, start_s: float = 100.0) -> None:
        self._harness = harness
        self._node = harness.node('test_sim_clock')
        self._pub = self._node.create_publisher(Clock, '/clock', 10)
        self.now_s = start_s
        self.watched: list[Node] = []

    def watch(self, *nodes: Node) -> None:
        """Nodes whose clocks :meth:`set` waits for."""
        self.watched.extend(nodes)

    def set(self, t_s: float) -> None:
        """Publish ``t_s`` on ``/clock`` and spin until every watched node's clock reads it."""
        self.now_s = t_s
        self._pub.publish(Clock(clock=_time_msg(t_s)))
        target_ns = round(t_s * 1e9)
        ok = self._harness.spin_until(lambda: all(
            n.get_clock().now().nanoseconds >= target_ns for n in self.watched))
        assert ok, f'nodes did not receive /clock = {t_s}'

    def advance(self, dt_s: float, steps: int = 1) -> None:
        """Move the clock forward by ``dt_s`` ``steps`` times, letting timers run in between."""
        for _ in range(steps):
            self.set(self.now_s + dt_s)
            self._harness.executor.spin_once(timeout_sec=0.01)


def _time_msg(t_s: float) -> TimeMsg:
    ns = round(t_s * 1e9)
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
