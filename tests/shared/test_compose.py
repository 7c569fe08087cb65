"""docker-compose.yml is the launcher's source of truth: check it resolves and validates."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import shutil
import subprocess

import pytest
import yaml

from shared.launcher import COMPOSE, compose_services, module_of


def test_every_compose_command_resolves_to_an_entry_point():
    specs = compose_services(profiles=("sim",))
    assert {s.name for s in specs} >= {"perception", "planner", "controller", "safety", "sim"}
    for s in specs:
        module = module_of(s)
        assert importlib.util.find_spec(module + ".__main__") is not None, (s.name, module)


def test_router_image_matches_installed_zenoh():
    doc = yaml.safe_load(COMPOSE.read_text())
    image = doc["services"]["router"]["image"]
    version = importlib.metadata.version("eclipse-zenoh")
    assert image == f"eclipse/zenoh:{version}", (image, version)
    assert "--no-multicast-scouting" in doc["services"]["router"]["command"]
    assert "tcp/0.0.0.0:7447" in doc["services"]["router"]["command"]
    for name, svc in doc["services"].items():
        if name != "router":
            assert svc["environment"]["IR_CONNECT"] == '["tcp/router:7447"]', name


@pytest.mark.skipif(
    shutil.which("docker-compose") is None,
    reason="Debian's docker-compose is not installed (apt-get install docker-compose)",
)
@pytest.mark.parametrize(
    "compose", ["docker-compose.yml", "deploy/robot.yml", "deploy/offboard.yml"]
)
def test_docker_compose_config_validates(compose):
    r = subprocess.run(
        ["docker-compose", "-f", str(COMPOSE.parent / compose), "--profile", "sim", "config", "-q"],
        capture_output=True,
        text=True,
        cwd=COMPOSE.parent,
    )
    assert r.returncode == 0, r.stderr
