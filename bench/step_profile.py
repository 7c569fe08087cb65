"""Where a lock-step benchmark step spends its time, per stage, for one method / scene / version.

A step is frame out -> stack -> command -> physics -> next frame out, as `run_episode` runs
it. Each stage's time is its own (exclusive of the timed stages it calls); "runtime overhead"
is the rest of the step (ServiceCore checks, InProcess delivery, message headers, the loop).

    .venv/bin/python bench/step_profile.py --method intentreact --seed 100001 --version 1
    .venv/bin/python bench/step_profile.py --compare /tmp/speed-base --methods intentreact,tango,robohop --versions 1,2

`--compare BASELINE_CHECKOUT` keeps two processes, one importing the baseline checkout's
code and one this checkout's, and runs the same episode in each in turn, `--rounds` times
(one episode at a time, so a load change on a shared machine hits both alike); it prints the
medians and the median of the paired ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from hashlib import sha1
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent

STAGES = (
    "render: scene update",
    "render: colour + depth pass",
    "render: segmentation pass",
    "render: decode depth + ids",
    "frame build (camera, truth, messages)",
    "perception",
    "planner",
    "controller: costmap",
    "controller: inference",
    "controller: other (baselines' planning)",
    "safety: BEV build",
    "safety: other (memory, refine, control)",
    "physics step",
    "runtime overhead",
)


class Profiler:
    """Exclusive wall time per stage, and per-step totals between frame publications."""

    def __init__(self) -> None:
        self._open: list[list[float]] = []  # per open timed call: time spent in timed children
        self.acc: dict[str, float] = defaultdict(float)
        self.steps: list[dict[str, float]] = []
        self._last: float | None = None

    def timed(self, fn: Callable, stage: str | Callable[..., str]) -> Callable:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            name = stage(*args) if callable(stage) else stage
            self._open.append([0.0])
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                child = self._open.pop()[0]
                self.acc[name] += dt - child
                if self._open:
                    self._open[-1][0] += dt

        return wrapper

    def boundary(self, fn: Callable) -> Callable:
        """Wrap the call whose return publishes a frame: it closes one step."""

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            out = fn(*args, **kwargs)
            now = time.perf_counter()
            if self._last is not None:
                row = dict(self.acc)
                row["total"] = (now - self._last) * 1.0
                row["runtime overhead"] = row["total"] - sum(self.acc.values())
                self.steps.append(row)
            self.acc.clear()
            self._last = now
            return out

        return wrapper

    def end_episode(self) -> None:
        self._last = None
        self.acc.clear()


def instrument(prof: Profiler) -> None:
    """Patch the simulator's classes and MuJoCo's render calls (this process only)."""
    from services.sim import render as render_mod
    from services.sim.logic import SimLogic
    from services.sim.world import Simulator

    mj = render_mod.mujoco
    seg_flag = mj.mjtRndFlag.mjRND_SEGMENT
    last_pass = ["render: colour + depth pass"]

    def pass_of(_rect: Any, scene: Any, _ctx: Any) -> str:
        last_pass[0] = (
            "render: segmentation pass" if scene.flags[seg_flag] else "render: colour + depth pass"
        )
        return last_pass[0]

    mj.mjv_updateScene = prof.timed(mj.mjv_updateScene, "render: scene update")
    mj.mjr_render = prof.timed(mj.mjr_render, pass_of)
    mj.mjr_readPixels = prof.timed(mj.mjr_readPixels, lambda *a: last_pass[0])
    render_mod.Renderer.render = prof.timed(
        render_mod.Renderer.render, "render: decode depth + ids"
    )
    frame = "frame build (camera, truth, messages)"
    Simulator.render = prof.timed(Simulator.render, frame)
    Simulator.step = prof.timed(Simulator.step, "physics step")
    SimLogic.observe = prof.boundary(prof.timed(SimLogic.observe, frame))


def instrument_stack(prof: Profiler, stack: Any) -> None:
    """Time each service logic of an InProcess stack, and the controller's and safety's parts."""
    cores = stack.cores
    for name in ("perception", "planner"):
        logic = cores[name].logic
        logic.handle = prof.timed(logic.handle, name)
    ctrl = cores["controller"].logic
    ctrl.handle = prof.timed(ctrl.handle, "controller: other (baselines' planning)")
    # the network the method runs: the frozen one (`net`), or, in checkouts before it, the module
    for attr in ("net", "model"):
        if hasattr(ctrl.method, attr):
            setattr(
                ctrl.method, attr, prof.timed(getattr(ctrl.method, attr), "controller: inference")
            )
            break
    safety = cores["safety"].logic
    safety.handle = prof.timed(safety.handle, "safety: other (memory, refine, control)")
    safety.builder.build = prof.timed(safety.builder.build, "safety: BEV build")


class EpisodeRunner:
    """One method's episode in one scene, set up once and run on demand under the profiler."""

    def __init__(
        self,
        method_name: str,
        seed: int,
        version: int,
        task: str,
        index: int,
        escape_toward: str = "",
    ) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        import torch

        torch.set_num_threads(1)  # as the benchmark's workers
        from evaluation import methods as registry
        from evaluation.episode import run_episode, sim_logic_for
        from evaluation.stack import StackOptions, build_stack, map_for
        from services.controller import methods as controller_methods
        from services.controller.model import load_checkpoint
        from services.sim.episodes import make_episodes
        from services.sim.geodesic import Geodesic
        from services.sim.scene import generate_scene
        from services.sim.world import Simulator

        self._run_episode, self._sim_logic_for = run_episode, sim_logic_for
        # where the spin escape heads, in a checkout that has the choice ("open" replays the
        # episodes of checkouts before the path escape, so a comparison runs the same steps)
        known = {f.name for f in dataclasses.fields(StackOptions)}
        extra = (
            {"escape_toward": escape_toward} if escape_toward and "escape_toward" in known else {}
        )
        self._build_stack, self._opts = build_stack, StackOptions(**extra)
        self.meta = {"method": method_name, "seed": seed, "version": version}
        self.method = registry.get(method_name)
        scene = generate_scene(seed, version)
        self.sim, self.geo = Simulator(scene), Geodesic(scene)
        self.ep = make_episodes(seed, task, index + 1, geodesic=self.geo)[index]
        self.root = str(Path(registry.__file__).resolve().parent.parent)
        digest = sha1(self.root.encode()).hexdigest()[:10]
        cache = Path(tempfile.gettempdir()) / "ir-step-profile" / digest
        self.map_path = map_for(self.ep, self.sim, cache / f"v{version}")
        weights = self.method.weights_path
        self.model = load_checkpoint(weights).build().eval() if weights else None
        self.prof = Profiler()
        instrument(self.prof)
        controller_methods.costmap_from_guidance = self.prof.timed(
            controller_methods.costmap_from_guidance, "controller: costmap"
        )
        self.episode()  # warm-up: GL context, lookup tables, torch's first call
        self.prof.steps.clear()

    def episode(self) -> int:
        m = self.method
        stack = self._build_stack(
            m, self.map_path, self.ep.goal_object, self._opts, model=self.model
        )
        instrument_stack(self.prof, stack)
        res = self._run_episode(self.ep, stack, self._sim_logic_for(self.sim, self.geo), m.name)
        self.prof.end_episode()
        self.steps = res.steps
        return res.steps

    def summary(self) -> dict:
        """Stage p50 / mean over the steps profiled since the last summary."""
        steps, self.prof.steps = self.prof.steps, []
        total = [s["total"] * 1e3 for s in steps]
        stages = {}
        for name in STAGES:
            vals = [s.get(name, 0.0) * 1e3 for s in steps]
            stages[name] = {"p50": statistics.median(vals), "mean": statistics.fmean(vals)}
        return {
            **self.meta,
            "episode_steps": self.steps,
            "steps": len(steps),
            "step_p50": statistics.median(total),
            "step_mean": statistics.fmean(total),
            "stages": stages,
            "root": self.root,
        }


def profile(method_name: str, seed: int, version: int, task: str, index: int, repeats: int) -> dict:
    """Run the episode once to warm up, then `repeats` times under the profiler."""
    runner = EpisodeRunner(method_name, seed, version, task, index)
    for _ in range(repeats):
        runner.episode()
    runner.sim.close()
    return runner.summary()


def print_profile(p: dict) -> None:
    print(
        f"{p['method']} seed {p['seed']} scene version {p['version']}: {p['steps']} steps "
        f"({p['episode_steps']} per episode), step p50 {p['step_p50']:.2f} ms, "
        f"mean {p['step_mean']:.2f} ms  [{p['root']}]"
    )
    print(f"  {'stage':42s} {'p50 ms':>8s} {'mean ms':>8s} {'share':>6s}")
    for name, s in p["stages"].items():
        share = s["mean"] / p["step_mean"] * 100
        print(f"  {name:42s} {s['p50']:8.2f} {s['mean']:8.2f} {share:5.1f}%")


class Child:
    """A profiling process importing `root`'s code; runs one episode per request."""

    def __init__(self, root: Path, method: str, a: argparse.Namespace, version: int) -> None:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--root", str(root), "--serve"]
        cmd += ["--method", method, "--version", str(version), "--seed", str(a.seed)]
        cmd += ["--task", a.task, "--index", str(a.index), "--escape-toward", a.escape_toward]
        env = {**os.environ, "PYTHONPATH": str(root)}
        env.setdefault("MUJOCO_GL", "egl")
        self.root = root
        self.proc = subprocess.Popen(
            cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        self._read()  # ready after its warm-up episode

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"profile under {self.root} failed (see its stderr above)")
        return json.loads(line)

    def episode(self) -> dict:
        self.proc.stdin.write("run\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def serve(a: argparse.Namespace) -> None:
    runner = EpisodeRunner(a.method, a.seed, a.version, a.task, a.index, a.escape_toward)
    print(json.dumps({"ready": True}), flush=True)
    for _ in sys.stdin:
        runner.episode()
        print(json.dumps(runner.summary()), flush=True)
    runner.sim.close()


def compare(a: argparse.Namespace) -> None:
    base, new = Path(a.compare).resolve(), REPO
    print(
        f"baseline {base}  vs  this checkout {new}: one episode each in turn, {a.rounds} rounds; "
        "medians over the rounds of each episode's step p50 / mean, and of the paired ratios"
    )
    print(
        f"{'method':12s} {'version':>7s} {'steps':>5s} {'base p50':>9s} {'new p50':>8s} "
        f"{'base mean':>9s} {'new mean':>8s} {'speed-up':>8s}"
    )
    for version in (int(v) for v in a.versions.split(",")):
        for method in a.methods.split(","):
            kids = {"base": Child(base, method, a, version), "new": Child(new, method, a, version)}
            runs: dict[str, list[dict]] = {"base": [], "new": []}
            for _ in range(a.rounds):
                for k, child in kids.items():
                    runs[k].append(child.episode())
            for child in kids.values():
                child.close()
            if runs["base"][0]["episode_steps"] != runs["new"][0]["episode_steps"]:
                print(f"  {method} v{version}: the episodes differ in length, results changed!")
            med = {
                k: {m: statistics.median(r[m] for r in v) for m in ("step_p50", "step_mean")}
                for k, v in runs.items()
            }
            ratio = statistics.median(
                b["step_mean"] / n["step_mean"]
                for b, n in zip(runs["base"], runs["new"], strict=True)
            )
            print(
                f"{method:12s} {version:7d} {runs['new'][0]['episode_steps']:5d} "
                f"{med['base']['step_p50']:9.2f} {med['new']['step_p50']:8.2f} "
                f"{med['base']['step_mean']:9.2f} {med['new']['step_mean']:8.2f} "
                f"{ratio:7.2f}x",
                flush=True,
            )
            if a.verbose:
                for k in ("base", "new"):
                    r = sorted(runs[k], key=lambda x: x["step_mean"])
                    print_profile(r[len(r) // 2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="intentreact")
    ap.add_argument("--methods", default="intentreact,tango,robohop", help="with --compare")
    ap.add_argument("--seed", type=int, default=100001)
    ap.add_argument("--version", type=int, default=1, help="scene generator version")
    ap.add_argument("--versions", default="1,2", help="with --compare")
    ap.add_argument("--task", default="imitate")
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=2, help="profiled episodes after a warm-up")
    ap.add_argument("--rounds", type=int, default=7, help="with --compare")
    ap.add_argument("--compare", default=None, metavar="BASELINE_CHECKOUT")
    ap.add_argument("--verbose", action="store_true", help="with --compare: stage tables too")
    ap.add_argument(
        "--escape-toward",
        default="",
        help="where the spin escape heads (default: the checkout's own); 'open' with --compare "
        "against a checkout from before the path escape runs the same episode in both",
    )
    ap.add_argument("--root", default=str(REPO), help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.compare:
        compare(a)
        return
    sys.path.insert(0, a.root)
    if a.serve:
        serve(a)
        return
    p = profile(a.method, a.seed, a.version, a.task, a.index, a.repeats)
    if a.json:
        print(json.dumps(p))
    else:
        print_profile(p)


if __name__ == "__main__":
    main()
