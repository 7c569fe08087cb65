"""Several services in one process on the same keys: python -m services.colocate perception
planner controller safety

Each named service is built exactly as its own entry point builds it (config from the same
environment variables) and runs under `shared.service.run_services`: messages between them
are handed over in memory, everything still goes out on Zenoh for the rest of the stack, and
each keeps its own liveliness token and stats. For hosts where the hops cost more than
process isolation is worth; `intentreact up --colocate a,b,c` runs the same placement from
docker-compose.yml."""

from __future__ import annotations

import importlib
import sys

from shared.service import run_services

KNOWN = ("perception", "planner", "controller", "safety", "sim", "camera", "viz")


def build(names: list[str]) -> dict:
    bad = [n for n in names if n not in KNOWN]
    if bad or not names:
        raise SystemExit(
            f"colocate: unknown service(s) {bad or names}: choose from {', '.join(KNOWN)}"
        )
    if len(set(names)) != len(names):
        raise SystemExit(f"colocate: a service is named twice in {names}")
    return {n: importlib.import_module(f"services.{n}.__main__").build() for n in names}


def main() -> None:
    names = [n for arg in sys.argv[1:] for n in arg.split(",") if n]
    run_services(build(names))


if __name__ == "__main__":
    main()
