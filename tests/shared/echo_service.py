"""A minimal real service for runtime tests: republishes IntentSelect from IR_ECHO_IN to
IR_ECHO_OUT through the production `run_service` lifecycle."""

from __future__ import annotations

from pydantic_settings import SettingsConfigDict

from shared.messages import IntentSelect
from shared.service import Logic, Reject, ServiceConfig, run_service


class EchoConfig(ServiceConfig):
    model_config = SettingsConfigDict(env_prefix="IR_ECHO_", extra="ignore")
    name: str = "echo"
    in_key: str = "test/in"
    out_key: str = "test/out"
    ignore_sigterm: bool = False


class EchoLogic(Logic):
    def __init__(self, cfg: EchoConfig) -> None:
        self.inputs = {cfg.in_key: (IntentSelect, "fifo")}
        self.out_key = cfg.out_key
        self.outputs = {cfg.out_key: IntentSelect}

    def handle(self, key, msg, now):
        if msg.source == "reject-me":
            raise Reject("bad_source", msg.source)
        return [(self.out_key, IntentSelect(**msg.header(), source=msg.source))]


if __name__ == "__main__":
    cfg = EchoConfig()
    run_service(cfg.name, cfg, EchoLogic(cfg))
