"""``run_node``: a signal that surfaces as a RuntimeError inside rclpy exits cleanly (issue 11).

Under load SIGTERM can land while rclpy's C++ takes a message; the KeyboardInterrupt of the
handler then comes out as a ``RuntimeError`` and the node exited with status 1 after its zero
command. The spin below reproduces that path: the signal is delivered inside the spin and the
interrupt is converted, as the C++ layer does.
"""

from __future__ import annotations

import signal

import pytest
from rclpy.node import Node

from hybrid_nav_ros.nodes import node_main

pytestmark = pytest.mark.ros


@pytest.fixture(autouse=True)
def restore_signal_handlers():
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


def _spin_interrupted_in_a_take(node: Node) -> None:
    try:
        signal.raise_signal(signal.SIGTERM)
    except KeyboardInterrupt:
        raise RuntimeError('Failed to take message: interrupted') from None


def test_runtime_error_after_a_signal_exits_cleanly_after_on_exit():
    exits = []
    code = node_main.run_node('probe', lambda: Node('run_node_probe'), [],
                              spin=_spin_interrupted_in_a_take, on_exit=exits.append)
    assert code == 0 and len(exits) == 1
    assert node_main.received_signals == [signal.SIGTERM]


def test_runtime_error_without_a_signal_is_a_crash():
    def broken(node: Node) -> None:
        raise RuntimeError('a real bug')
    with pytest.raises(RuntimeError, match='a real bug'):
        node_main.run_node('probe', lambda: Node('run_node_probe'), [], spin=broken)


def test_a_second_signal_during_the_exit_path_is_ignored():
    def on_exit(node: Node) -> None:
        signal.raise_signal(signal.SIGINT)          # impatient Ctrl-C while stopping
        exits.append(node)
    exits = []
    code = node_main.run_node('probe', lambda: Node('run_node_probe'), [],
                              spin=_spin_interrupted_in_a_take, on_exit=on_exit)
    assert code == 0 and len(exits) == 1
    assert node_main.received_signals == [signal.SIGTERM, signal.SIGINT]
