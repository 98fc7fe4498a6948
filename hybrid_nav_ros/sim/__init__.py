"""Simulation and evaluation: worlds, ray casting, robot models and offline closed loops.

* :mod:`.worlds` — the world file format and its loader.
* :mod:`.raycast` — the fake range sensor (what a lidar sees of the world).
* :mod:`.pointmass` — the simulated point mass of the ROS loop (paper eq. 1).
* :mod:`.unicycle_model` — the simulated differential-drive base and its offline loop.
* :mod:`.clock_follower` — the steps of a simulator that follows another one's ``/clock``.
* :mod:`.closed_loop` — the offline point-mass closed loop and its trajectory record.
* :mod:`.random_worlds` — the random world families of the benchmarks.

May use the controller's and perception's types; never imports rclpy.
"""
