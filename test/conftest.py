"""Test-wide settings: headless plotting; per-run ROS isolation for node tests."""

import os

os.environ.setdefault('MPLBACKEND', 'Agg')
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'OFF')
