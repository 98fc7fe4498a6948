"""Perception: a LaserScan turned into obstacles the controller can use.

* :mod:`.laser` — the laser's mount on the robot (frame and offset).
* :mod:`.scan` — clustering of the returns and the per-cluster disk fit (the lidar fit).
* :mod:`.tracker` — stable obstacle ids across scans.

Never imports simulation, baselines, bench, bags, tools, nodes or rclpy.
"""
