"""Style gate, as the ament_python template's test_flake8 (max line length 99)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.flake8
def test_flake8_is_clean():
    proc = subprocess.run([sys.executable, '-m', 'flake8', 'hybrid_nav_ros', 'test', 'setup.py'],
                          cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, 'flake8 found:\n' + proc.stdout + proc.stderr
