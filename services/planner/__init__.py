"""Planner service: object topological map (build, file), Dijkstra to the goal, 2-hop intent
and the swappable intent sources (paper §III-A/B)."""
