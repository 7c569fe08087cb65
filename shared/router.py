"""Embedded Zenoh router (a Python session in router mode) for local runs: no zenohd needed.

python -m shared.router            # listens on IR_LISTEN, default tcp/127.0.0.1:7447

With IR_ROUTER_USERS_FILE it refuses sessions that do not authenticate and applies the access
control of `shared.security` (privileged keys only from their roles); IR_ROUTER_CONNECT links
it to another router (a robot's and an offboard host's), over tls/ with IR_TLS_*.
"""

from __future__ import annotations

import json
import logging
import signal
import threading

import zenoh
from pydantic import field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from shared import security
from shared.bus import BusSettings, check_endpoints, zenoh_config
from shared.service import setup_logging


class RouterConfig(BaseSettings):
    """The router's own settings (env prefix `IR_ROUTER_`); listen endpoints, its identity
    towards linked routers and TLS files are the common `IR_*` bus settings."""

    model_config = SettingsConfigDict(env_prefix="IR_ROUTER_", extra="ignore")

    users_file: str = ""  # user:password per line; set: authentication required
    acl: bool = True  # with users_file: privileged keys only from their roles
    operators: list[str] = [security.OPERATOR]  # usernames holding the operator role
    # services whose processes connect to this router: a privileged key produced only by
    # them is refused when it arrives from a linked router
    local_services: list[str] = list(security.SERVICES)
    link_peers: list[str] = []  # identities (username / certificate CN) of linked routers
    connect: list[str] = []  # other routers to link to, e.g. ["tls/robot.local:7448"]

    @field_validator("connect")
    @classmethod
    def _endpoints(cls, v: list[str]) -> list[str]:
        return check_endpoints(v)


def router_settings(
    listen: list[str] | None = None, connect: list[str] | None = None
) -> BusSettings:
    s = BusSettings()
    return s.model_copy(
        update={
            "mode": "router",
            "listen": listen or s.listen or ["tcp/127.0.0.1:7447"],
            "connect": connect or [],
        }
    )


def router_config(settings: BusSettings, cfg: RouterConfig) -> zenoh.Config:
    c = zenoh_config(settings)
    if cfg.users_file:
        users = security.read_users(cfg.users_file)  # raises naming a malformed line
        c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(cfg.users_file))
        if cfg.acl:
            acl = security.acl_config(
                list(users), cfg.operators, cfg.local_services, cfg.link_peers
            )
            c.insert_json5("access_control", json.dumps(acl))
    return c


def main() -> None:
    setup_logging("INFO")
    zenoh.init_log_from_env_or("warn")  # link, authentication and TLS failures; RUST_LOG=info
    log = logging.getLogger("intentreact.router")
    cfg = RouterConfig()
    settings = router_settings(connect=cfg.connect)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(router_config(settings, cfg)) as session:
        log.info(
            "service=router listen=%s connect=%s auth=%s acl=%s zid=%s up",
            settings.listen,
            settings.connect,
            bool(cfg.users_file),
            bool(cfg.users_file and cfg.acl),
            session.zid(),
        )
        stop.wait()
    log.info("service=router stopped")


if __name__ == "__main__":
    main()
