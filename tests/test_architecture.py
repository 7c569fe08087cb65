"""The layering rules (pyproject.toml [tool.importlinter]) hold, fail on a deliberate
violation, and the light hosts import no heavy or foreign package."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("shared", "services", "training", "evaluation", "intentreact", "recording")
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(cwd: Path) -> subprocess.CompletedProcess:
    assert LINT.exists(), f"{LINT} missing: pip install -e .[dev] installs import-linter"
    return subprocess.run(
        [str(LINT), "--config", str(cwd / "pyproject.toml"), "--no-cache"],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        env={"PYTHONPATH": str(cwd), "PATH": "/usr/bin:/bin"},
    )


def test_import_rules_hold():
    r = _lint(REPO)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout


def test_import_rule_fails_on_a_deliberate_violation(tmp_path):
    for pkg in PACKAGES:
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    victim = tmp_path / "services" / "safety" / "logic.py"
    victim.write_text(
        victim.read_text() + "\nfrom services.planner.guidance import frame_guidance  # noqa\n"
    )
    r = _lint(tmp_path)
    assert r.returncode != 0, r.stdout
    assert "services are independent of each other BROKEN" in r.stdout, r.stdout
    assert "services.safety.logic -> services.planner.guidance" in r.stdout, r.stdout


def _loaded_by(module: str) -> set[str]:
    code = f"import sys, {module}; print('\\n'.join(sorted(sys.modules)))"
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    return set(r.stdout.split())


def test_safety_host_imports_no_torch_mujoco_or_planner():
    loaded = _loaded_by("services.safety.__main__")
    heavy = {m for m in loaded if m.split(".")[0] in ("torch", "mujoco", "matplotlib")}
    assert not heavy, sorted(heavy)[:10]
    assert not {m for m in loaded if m.startswith("services.planner")}
    assert "services.safety.logic" in loaded  # the probe really loaded the service


def test_perception_host_imports_no_planner_or_torch():
    loaded = _loaded_by("services.perception.__main__")
    assert not {m for m in loaded if m.startswith(("services.planner", "services.sim"))}
    assert not {m for m in loaded if m.split(".")[0] in ("torch", "mujoco")}
    assert "services.perception.logic" in loaded
