"""The numba kernels compile on first use and leave the processes that never call one light."""

from __future__ import annotations

import subprocess
import sys

import numpy as np

from hybrid_nav_ros import compiled
from hybrid_nav_ros.control import gate


def test_node_modules_that_run_no_kernel_do_not_import_numba():
    # numba takes 0.4-0.8 s to import: the simulator and range sensor never call a kernel
    code = ('import sys, hybrid_nav_ros.nodes.simulator_node, hybrid_nav_ros.nodes.'
            'range_sensor_node, hybrid_nav_ros.nodes.controller_node; '
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == 'False'


def test_a_kernel_runs_through_its_stand_in_and_the_package_holds_the_dispatcher():
    @compiled.kernel
    def doubled(values: np.ndarray) -> np.ndarray:
        return 2.0 * values

    assert doubled(np.arange(3.0)).tolist() == [0.0, 2.0, 4.0]
    assert doubled.signatures                          # numba's dispatcher behind it
    gate.least_distance(np.ones((1, 2)), 0.0, 0.0)
    assert not isinstance(gate.least_distance, compiled._Kernel)
