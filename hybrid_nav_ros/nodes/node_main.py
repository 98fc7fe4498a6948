"""The ``main()`` pattern every console-script node of the package shares (controller.md §8.8).

rclpy's own signal handlers shut the context down before user code runs, so a node could not
publish (the controller's zero command) or finish its work (the recorder's bag) on SIGINT or
SIGTERM. Here rclpy starts with ``SignalHandlerOptions.NO`` and both signals raise
``KeyboardInterrupt`` instead: the spin ends, ``on_exit`` runs and the node is destroyed while
the context is still valid, then rclpy shuts down. Used by controller, simulator,
range_sensor, recorder and player (:func:`run_node`) and by bringup (:func:`init_ros`).

Signals are served whatever the node waits for: :func:`spin` never waits longer than
:data:`SIGNAL_POLL_S` in rcl (``rclpy.spin`` waits without a timeout, so a node whose only
timers run on a ROS clock that never starts, ``use_sim_time:=true`` without ``/clock``, never
returned to Python and ignored SIGINT/SIGTERM). Only the first signal raises: a second one
during the exit path is ignored, so the zero command and the bag are finished. The interrupt
can surface as a ``RuntimeError`` when it lands inside rclpy's C++ (a message take under
load); after a signal that is treated as the interrupt, not as a crash.
"""

from __future__ import annotations

import signal
import sys
from typing import Any, Callable, Sequence, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, Executor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..errors import HybridNavError

NodeT = TypeVar('NodeT', bound=Node)
#: Exit code of a node that stopped on bad input (parameters, world, bag) unless told otherwise.
EXIT_BAD_INPUT = 2
#: Longest single wait in rcl [s] of :func:`spin`: the latency of serving a signal.
SIGNAL_POLL_S = 0.1
#: Signals received since :func:`install_signal_handlers` (numbers, in order).
received_signals: list[int] = []


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    received_signals.append(signum)
    if len(received_signals) == 1:
        raise KeyboardInterrupt


def install_signal_handlers() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt once (SignalHandlerOptions.NO; §8.8 of
    docs/controller.md)."""
    received_signals.clear()
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    signal.signal(signal.SIGINT, _raise_keyboard_interrupt)


def spin(node: Node, executor: Executor | None = None) -> None:
    """``rclpy.spin`` whose waits end every :data:`SIGNAL_POLL_S`, so signals are served."""
    executor = rclpy.get_global_executor() if executor is None else executor
    executor.add_node(node)
    try:
        while executor.context.ok():
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
    finally:
        executor.remove_node(node)


def init_ros(args: Sequence[str] | None = None, context: Context | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers, and :func:`install_signal_handlers`."""
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    install_signal_handlers()


def run_node(program: str, make_node: Callable[[], NodeT], args: list[str] | None = None, *,
             spin: Callable[[NodeT], Any] = spin,
             on_exit: Callable[[NodeT], Any] | None = None,
             failure_code: int = EXIT_BAD_INPUT) -> int:
    """Init rclpy, build one node and ``spin`` it until it returns or SIGINT/SIGTERM.

    ``on_exit(node)`` runs on every way out once the node exists, before ``destroy_node``
    and while the context is valid (the controller publishes its zero command there). A
    :class:`HybridNavError` while building or spinning (bad parameter, world, bag) is printed
    as ``<program>: error: ...`` (``program``: the console script) and gives
    ``failure_code``; otherwise the exit code is 0, also for a ``RuntimeError`` raised
    after SIGINT/SIGTERM arrived (the interrupt inside rclpy's C++, module docstring).
    """
    init_ros(args)
    node: NodeT | None = None
    code = 0
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if not received_signals:
            raise
    except HybridNavError as err:
        print(f'{program}: error: {err}', file=sys.stderr)
        code = failure_code
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
