"""Perception service, ground-truth mode: matches each visible instance of a camera frame to
map nodes (GT ids) near the localised map image (the paper's GT-PR setting)."""
