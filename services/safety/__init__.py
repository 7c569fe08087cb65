"""Safety service: BEV traversability from depth, feasibility-aware waypoint refinement,
the velocity control law and the input watchdog — the last process before the wheels.

Public API: `bev.BevBuilder` / `bev.GridSpec`, `memory.ObstacleMemory`,
`refine.refine_waypoint`, `control_law.control_law`, `arc_check.limit_speed`,
`logic.SafetyLogic`, `config.SafetyConfig`.
"""
