"""Shared fixtures: a fresh router + key prefix per test, logs dumped on failure."""

from __future__ import annotations

import uuid

import pytest

from shared.procs import Cluster


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


def _cluster(request, secrets_dir=None):
    c = Cluster(robot_id=f"t{uuid.uuid4().hex[:10]}", secrets_dir=secrets_dir)
    c.start_router()
    yield c
    c.close()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        print(c.logs())


@pytest.fixture
def cluster(request):
    """A router on its own loopback port with multicast scouting off; a unique robot id
    gives every test its own key prefix. Start services with cluster.start(name, module)."""
    yield from _cluster(request)


@pytest.fixture
def secure_cluster(request, tmp_path):
    """`cluster` with fresh credentials: the router demands authentication and applies access
    control; each process started authenticates as its name, `bus(user)` as `user`."""
    from shared import security

    security.make_credentials(tmp_path / "secrets")
    yield from _cluster(request, tmp_path / "secrets")


def pytest_collection_modifyitems(session, config, items):
    # "No tests ran" must be impossible, not hidden: an empty selection is an error.
    if not items:
        raise pytest.UsageError("no tests collected: check the test paths and -k/-m filters")
