"""Pure parts of authentication and access control: the users file, generated secrets, the
access-control list a router gets, and the settings that refuse a half-made TLS setup."""

from __future__ import annotations

import stat
import subprocess

import pytest
from pydantic import ValidationError

from shared import security
from shared.bus import BusSettings, zenoh_config
from shared.launcher import REPO, compose_services
from shared.router import RouterConfig, router_config, router_settings


def _policy_subjects(acl: dict, rule_key: str) -> set[str]:
    """Usernames / certificate names refused `rule_key` (a key suffix) by `acl`."""
    rid = next(r["id"] for r in acl["rules"] if r["key_exprs"] == [f"intentreact/*/{rule_key}"])
    subjects = {s["id"]: s for s in acl["subjects"]}
    out = set()
    for p in acl["policies"]:
        if rid in p["rules"]:
            for sid in p["subjects"]:
                s = subjects[sid]
                out |= {f"user:{u}" for u in s.get("usernames", [])}
                out |= {f"cert:{c}" for c in s.get("cert_common_names", [])}
    return out


def test_only_the_roles_of_a_privileged_key_escape_its_deny_rule():
    users = ["perception", "planner", "controller", "safety", "sim", "operator", "alice"]
    acl = security.acl_config(users, operators=["operator", "alice"])
    assert acl["default_permission"] == "deny"
    refused_cmd = _policy_subjects(acl, "safety/cmd")
    assert "user:safety" not in refused_cmd
    assert {"user:controller", "user:operator", "user:alice"} <= refused_cmd
    for k in ("intent/select", "intent/operator", "goal", "teleop/cmd", "sim/reset"):
        refused = _policy_subjects(acl, k)
        assert "user:operator" not in refused and "user:alice" not in refused, k
        assert {"user:safety", "user:controller", "user:planner"} <= refused, k
    # the odometry perception and safety carry their poses by: the simulator or a base driver
    base = security.acl_config([*users, "base"], operators=["operator", "alice"])
    refused_odom = _policy_subjects(base, "base/odom")
    assert not {"user:sim", "user:base"} & refused_odom
    assert {"user:controller", "user:operator", "user:alice"} <= refused_odom
    # an empty subject would match every identity: none may be emitted
    assert all(s.get("usernames") or s.get("cert_common_names") for s in acl["subjects"])


def test_a_linked_router_carries_operator_keys_but_not_a_locally_produced_one():
    robot = security.acl_config(
        ["sim", "perception", "safety", "viz"],
        local_services=["sim", "perception", "safety"],
        link_peers=["offboard"],
    )
    assert {"user:offboard", "cert:offboard"} <= _policy_subjects(robot, "safety/cmd")
    assert not {"user:offboard", "cert:offboard"} & _policy_subjects(robot, "intent/select")
    offboard = security.acl_config(
        ["planner", "controller", "operator"],
        local_services=["planner", "controller"],
        link_peers=["robot"],
    )
    assert not {"user:robot", "cert:robot"} & _policy_subjects(offboard, "safety/cmd")
    assert "user:controller" in _policy_subjects(offboard, "safety/cmd")
    with pytest.raises(ValueError, match="at least one"):
        security.acl_config([])


def test_credentials_are_private_kept_on_rerun_and_read_back(tmp_path):
    d = tmp_path / "s"
    first = security.make_credentials(d, ["safety", "operator"])
    assert stat.S_IMODE((d / "users.txt").stat().st_mode) == 0o600
    assert stat.S_IMODE(security.password_path(d, "safety").stat().st_mode) == 0o600
    again = security.make_credentials(d, ["safety", "viz"])
    assert again["safety"] == first["safety"] and set(again) == {"safety", "operator", "viz"}
    assert security.read_users(d / "users.txt") == again
    assert security.read_password(security.password_path(d, "viz")) == again["viz"]


def test_a_malformed_users_file_names_its_line(tmp_path):
    p = tmp_path / "users.txt"
    p.write_text("# comment\nsafety:pw\nbroken-line\n")
    with pytest.raises(ValueError, match=r"users.txt:3"):
        security.read_users(p)
    p.write_text("bad/name:pw\n")
    with pytest.raises(ValueError, match="bad/name"):
        security.read_users(p)


def test_certificates_chain_to_the_ca_and_carry_the_name(tmp_path):
    d = tmp_path / "s"
    (robot,) = security.make_certs(d, ["robot"], hosts=["10.0.0.7", "robot.local"])
    ca = d / security.CA_FILE
    subprocess.run(["openssl", "verify", "-CAfile", str(ca), str(robot)], check=True)
    text = subprocess.run(
        ["openssl", "x509", "-in", str(robot), "-noout", "-subject", "-ext", "subjectAltName"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "CN = robot" in text and "10.0.0.7" in text and "robot.local" in text
    assert stat.S_IMODE((d / "robot.key").stat().st_mode) == 0o600
    ca_before = ca.read_bytes()
    security.make_certs(d, ["offboard"])  # the same CA signs later certificates
    assert ca.read_bytes() == ca_before


def test_settings_refuse_half_made_security(tmp_path, monkeypatch):
    for var in ("IR_USER", "IR_PASSWORD", "IR_PASSWORD_FILE", "IR_TLS_CA"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(ValidationError, match="IR_TLS_CA"):
        BusSettings(connect=["tls/127.0.0.1:7448"])
    with pytest.raises(ValidationError, match="give both"):
        BusSettings(tls_cert=str(tmp_path / "x.pem"))
    with pytest.raises(ValidationError, match="no such file"):
        BusSettings(user="safety", password_file=str(tmp_path / "missing.password"))
    with pytest.raises(ValueError, match="IR_PASSWORD"):
        zenoh_config(BusSettings(user="safety"))
    zenoh_config(BusSettings(user="safety", password="pw"))  # the environment form works


def test_router_config_takes_the_users_file_and_its_acl(tmp_path):
    d = tmp_path / "s"
    security.make_credentials(d)
    cfg = RouterConfig(users_file=str(d / "users.txt"), link_peers=["offboard"])
    router_config(router_settings(["tcp/127.0.0.1:7447"]), cfg)  # zenoh accepts the keys
    bad = tmp_path / "bad.txt"
    bad.write_text("nocolon\n")
    with pytest.raises(ValueError, match="bad.txt:1"):
        router_config(router_settings(), RouterConfig(users_file=str(bad)))


def test_the_split_compose_files_place_every_service_once():
    robot = {s.name: s for s in compose_services(REPO / "deploy/robot.yml", ("sim", "camera"))}
    offboard = {s.name: s for s in compose_services(REPO / "deploy/offboard.yml")}
    assert set(robot) == {"perception", "safety", "sim", "camera"}
    assert set(offboard) == {"planner", "controller"}
    for s in [*robot.values(), *offboard.values()]:
        assert s.env["IR_USER"] == s.name, s.name
        assert s.env["IR_PASSWORD_FILE"] == f"/run/secrets/{s.name}.password"
    main = {s.name for s in compose_services(profiles=("sim", "camera"))} - {"viz"}
    assert set(robot) | set(offboard) == main
