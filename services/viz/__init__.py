"""Visualisation service: the stack's messages as standard Foxglove schemas, served live on
a Foxglove WebSocket server and/or written to MCAP (camera, object costmap, BEV with raw and
refined waypoints, intent, pose and trajectory, object graph with the planned path).

Optional (compose profile `viz`, extra `[viz]`): nothing in the stack reads what it publishes.
"""
