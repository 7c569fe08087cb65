"""Recording tools (not a runtime service): `record` writes every sample under a robot's key
prefix into an MCAP file, `replay` republishes one with its original timing (the mock camera
of integration tests), `info` summarises one, `teach` records a teach-run traversal while an
operator drives, `teleop` drives the robot from the keyboard through the safety service.
Runtime services never import this package (pyproject.toml [tool.importlinter])."""
