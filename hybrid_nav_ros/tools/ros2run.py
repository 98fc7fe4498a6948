"""``ros2 run`` without ros2cli: the same executable lookup, for installs and tests.

Usage: ``python -m hybrid_nav_ros.tools.ros2run PACKAGE EXECUTABLE [ARGS ...]``, e.g.
``python -m hybrid_nav_ros.tools.ros2run hybrid_nav_ros controller --ros-args -r __ns:=/r1``.

Lookup as ``ros2run`` does (ros2/ros2cli@jazzy, controller.md §8.1): the package prefix from
the ament index on ``AMENT_PREFIX_PATH`` (``ament_index_python.get_package_prefix``), then a
walk of ``<prefix>/lib/<package>`` skipping dot-directories for an executable file with that
exact name. The child gets every argument after the executable name, ``--ros-args``
included; a Ctrl-C reaches it directly (same process group), and this tool keeps waiting
so the child can shut down cleanly, then returns its exit code.
"""

from __future__ import annotations

import os
import subprocess
import sys
from typing import Sequence

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


class ExecutableNotFound(LookupError):
    """No, or more than one, executable of that name in the package's lib folder."""


def find_executable(package: str, executable: str) -> str:
    """Path of ``executable`` of ``package``, exactly as ``ros2 run`` resolves it."""
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError, OSError) as err:
        raise ExecutableNotFound(f'package {package!r} not found: {err}') from None
    base = os.path.join(prefix, 'lib', package)
    hits = []
    for folder, subfolders, files in os.walk(base):
        subfolders[:] = [d for d in subfolders if not d.startswith('.')]
        hits += [os.path.join(folder, f) for f in files
                 if f == executable and os.access(os.path.join(folder, f), os.X_OK)]
    if len(hits) != 1:
        problem = 'No executable found' if not hits else f'Multiple executables found: {hits}'
        raise ExecutableNotFound(f'{problem} ({executable!r} in {base})')
    return hits[0]


def main(argv: Sequence[str] | None = None) -> int:
    """Resolve and run; exit code of the child, 1 if the lookup fails."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        print('usage: python -m hybrid_nav_ros.tools.ros2run PACKAGE EXECUTABLE [ARGS ...]',
              file=sys.stderr)
        return 2
    try:
        path = find_executable(args[0], args[1])
    except ExecutableNotFound as err:
        print(err, file=sys.stderr)
        return 1
    child = subprocess.Popen([path, *args[2:]])
    while True:
        try:
            return child.wait()
        except KeyboardInterrupt:
            continue                  # the child got the same SIGINT; wait for it to exit


if __name__ == '__main__':
    sys.exit(main())
