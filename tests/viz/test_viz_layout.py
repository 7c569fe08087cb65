"""docs/foxglove_layout.json matches the channels the service publishes: every topic it
names exists, every image channel has a panel, every panel in the tree is configured."""

from __future__ import annotations

import json
from pathlib import Path

from services.viz.logic import BEV_IMAGE, CAMERA, COSTMAP, GRAPH, PATH, STATUS, TOPICS

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json"


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_layout_names_only_published_topics_and_shows_the_panels():
    layout = json.loads(LAYOUT.read_text())
    configs = layout["configById"]
    assert sorted(_panels(layout["layout"])) == sorted(configs)
    named: set[str] = set()
    for cfg in configs.values():
        image = cfg.get("imageMode", {})
        named |= {image[k] for k in ("imageTopic", "calibrationTopic") if k in image}
        named |= set(cfg.get("topics", {}))
        named |= {cfg["topicPath"]} if "topicPath" in cfg else set()
        named |= {p["value"].split(".", 1)[0] for p in cfg.get("paths", [])}
    assert named <= set(TOPICS), named - set(TOPICS)
    images = {c["imageMode"]["imageTopic"] for k, c in configs.items() if k.startswith("Image!")}
    assert images == {CAMERA, COSTMAP, BEV_IMAGE}
    scene = next(c for k, c in configs.items() if k.startswith("3D!"))
    assert {GRAPH, PATH} <= {t for t, s in scene["topics"].items() if s["visible"]}
    assert STATUS in named
