"""The controller: the paper's hybrid feedback law and what the controller node runs around it.

* :mod:`.params` — the parameter set (units, ranges, profiles) and the dataclass field machinery.
* :mod:`.geometry` — the obstacle set, its frame and the wedge sets H_q with their distances.
* :mod:`.potentials` — V_o, the barrier B and the hybrid potential V_q (paper eq. 8).
* :mod:`.automaton` — flow and jumps of the hybrid automaton (q, c, ℓ; D1a/D1b/D2/D3).
* :mod:`.unicycle_mapping` — the hybrid command mapped to (v, ω) of a differential drive.
* :mod:`.final_approach` — a differential drive's base_link onto the goal (and its yaw).
* :mod:`.command_watch` — warnings when nothing executes the commands (no subscriber, stall).
* :mod:`.pipeline` — the node-side pipeline: input checks, perception, tick, command.

Never imports simulation, baselines, bench, bags, tools, nodes or rclpy.
"""
