"""Compiled kernels: the one place the package meets numba.

The 360-beam scan → command step does a few passes over a few hundred returns. In numpy
each pass is a handful of calls whose fixed cost (about 1 µs each), not the per-return
arithmetic, sets the time; a loop compiled by numba makes one pass for what took ten calls.
Only the per-return loops are compiled (the gate's contact distances, the scan's validity
and return placement, the circle fits); the logic over a handful of shapes stays Python.

:data:`kernel` compiles on the first call and caches the machine code next to the module
(``__pycache__``, or numba's user cache directory when that is read-only), so a later process
loads it in milliseconds instead of compiling again. ``fastmath`` stays off: the kernels give
the results of the numpy expressions they replace, to rounding.
"""

from __future__ import annotations

import numba

#: Decorator of every compiled kernel: nopython mode, cached, the GIL released (a node's
#: other callbacks may run while the controller's tick computes).
kernel = numba.njit(cache=True, nogil=True)
