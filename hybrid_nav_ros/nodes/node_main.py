"""The ``main()`` pattern every console-script node of the package shares (controller.md §8.8).

rclpy's own signal handlers shut the context down before user code runs, so a node could not
publish (the controller's zero command) or finish its work (the recorder's bag) on SIGINT or
SIGTERM. Here rclpy starts with ``SignalHandlerOptions.NO`` and both signals raise
``KeyboardInterrupt`` instead: the spin ends, ``on_exit`` runs and the node is destroyed while
the context is still valid, then rclpy shuts down. Used by controller, simulator,
range_sensor, recorder and player (:func:`run_node`) and by bringup (:func:`init_ros`).
"""

from __future__ import annotations

import signal
import sys
from typing import Any, Callable, Sequence, TypeVar

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..errors import HybridNavError

NodeT = TypeVar('NodeT', bound=Node)
#: Exit code of a node that stopped on bad input (parameters, world, bag) unless told otherwise.
EXIT_BAD_INPUT = 2


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def install_signal_handlers() -> None:
    """SIGINT/SIGTERM raise KeyboardInterrupt (use SignalHandlerOptions.NO; controller.md §8.8)."""
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    signal.signal(signal.SIGINT, _raise_keyboard_interrupt)


def init_ros(args: Sequence[str] | None = None, context: Context | None = None) -> None:
    """``rclpy.init`` without rclpy's signal handlers, and :func:`install_signal_handlers`."""
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    install_signal_handlers()


def run_node(program: str, make_node: Callable[[], NodeT], args: list[str] | None = None, *,
             spin: Callable[[NodeT], Any] = rclpy.spin,
             on_exit: Callable[[NodeT], Any] | None = None,
             failure_code: int = EXIT_BAD_INPUT) -> int:
    """Init rclpy, build one node and ``spin`` it until it returns or SIGINT/SIGTERM.

    ``on_exit(node)`` runs on every way out once the node exists, before ``destroy_node``
    and while the context is valid (the controller publishes its zero command there). A
    :class:`HybridNavError` while building or spinning (bad parameter, world, bag) is printed
    as ``<program>: error: ...`` (``program``: the console script) and gives
    ``failure_code``; otherwise the exit code is 0.
    """
    init_ros(args)
    node: NodeT | None = None
    code = 0
    try:
        node = make_node()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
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
