"""Compiled kernels: the one place the package meets numba.

The 360-beam scan → command step does a few passes over a few hundred returns. In numpy
each pass is a handful of calls whose fixed cost (about 1 µs each), not the per-return
arithmetic, sets the time; a loop compiled by numba makes one pass for what took ten calls.
Only the per-return, per-tile, per-track and per-pair loops are compiled; the logic over a
handful of objects outside the per-scan path stays Python (docs/design.md "Compiled
kernels").

:func:`kernel` compiles a function with numba on its first call and caches the machine code,
so a later process loads it in milliseconds instead of compiling again. ``fastmath`` stays
off: the kernels give the results of the numpy expressions they replace, to rounding.

The cache lives in a directory named after a hash of every kernel module's source
(:func:`cache_directory`). numba checks only a kernel's own file for changes, so a kernel
that calls a kernel of another module would keep running the old callee's machine code after
that module changed; a new hash means a new, empty cache instead.

numba itself (0.4–0.8 s to import) is imported only when the first kernel is called, so the
processes that never run one (the simulator, the range sensor, the bag tools) start as fast
as before: until then a kernel is a stand-in that records its function. The first call turns
every recorded function into a numba dispatcher and puts the dispatchers in place of the
stand-ins in the package's modules, so kernels that call one another see dispatchers when
numba compiles them, and later calls from Python go to the dispatcher directly.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path
from typing import Any, Callable

#: The stand-ins of the kernels not compiled yet (emptied by the first call of any).
_PENDING: list['_Kernel'] = []
#: numba's decorator once imported (None before the first kernel call).
_njit: Callable[[Callable], Any] | None = None


class _Kernel:
    """A function to be compiled by numba on first use (module docstring)."""

    def __init__(self, function: Callable) -> None:
        self.function = function
        self.dispatcher: Any = None
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__
        self.__module__ = function.__module__
        self.__wrapped__ = function

    def __call__(self, *args: Any) -> Any:
        if self.dispatcher is None:
            _activate()
        return self.dispatcher(*args)

    def __getattr__(self, name: str) -> Any:
        if self.dispatcher is None:
            _activate()
        return getattr(self.dispatcher, name)


def kernel(function: Callable) -> Any:
    """Decorator of every compiled kernel: numba's nopython mode, cached, the GIL released
    (a node's other callbacks may run while the controller's tick computes); compiled on
    first use (module docstring)."""
    if _njit is not None:
        return _njit(function)
    stand_in = _Kernel(function)
    _PENDING.append(stand_in)
    return stand_in


def _activate() -> None:
    """Import numba, make every pending kernel a dispatcher and put the dispatchers in place of
    the stand-ins in the package's modules."""
    global _njit
    import numba
    directory = cache_directory()
    if directory is not None:
        numba.config.CACHE_DIR = str(directory)
    _njit = numba.njit(cache=True, nogil=True)
    pending = list(_PENDING)
    _PENDING.clear()
    for stand_in in pending:
        stand_in.dispatcher = _njit(stand_in.function)
    package = __name__.rpartition('.')[0]
    for name, module in list(sys.modules.items()):
        if module is None or not (name == package or name.startswith(package + '.')):
            continue
        namespace = vars(module)
        for key, value in list(namespace.items()):
            if isinstance(value, _Kernel) and value.dispatcher is not None:
                namespace[key] = value.dispatcher


def cache_directory() -> Path | None:
    """A writable directory for the kernels' machine code, named after a hash of the sources
    of every module with a kernel (module docstring): under ``NUMBA_CACHE_DIR`` when set,
    else the package's ``__pycache__``, else the user's cache directory; None when none is
    writable (numba then finds its own place, without the hash)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob('*.py')):
        source = path.read_bytes()
        if b'@kernel' in source:
            digest.update(path.relative_to(root).as_posix().encode() + b'\0' + source)
    name = f'numba-{digest.hexdigest()[:16]}'
    user = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'hybrid_nav_ros'
    bases = [Path(os.environ['NUMBA_CACHE_DIR'])] if os.environ.get('NUMBA_CACHE_DIR') else []
    for base in bases + [root / '__pycache__', user]:
        candidate = base / name
        try:
            candidate.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(candidate, os.W_OK):
            return candidate
    return None
