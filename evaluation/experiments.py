"""The paper's experiments (§IV) as jobs: one job = one method on one episode variant."""

from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass

import numpy as np

from services.sim.episodes import Episode, opposite_episode, turned_start

MAIN_TASKS = ("imitate", "alt_goal", "shortcut", "reverse")
MAIN_METHODS = ("robohop", "tango", "objectreact", "intentreact")
OPPOSITE_DEG = (0, 60, 120, 150, 180)
NOISE_DEG = (0, 5, 10, 20, 30)
NOISE_METHODS = ("intentreact",)
ABLATION_METHODS = ("base", "+intent", "+bev", "intentreact", "sign", "concat", "+dist")
# beside the paper's: TANGO's waypoints through the safety layer that keeps IntentReact off
# the walls, on the main tasks' episodes (how much of TANGO's lead is sliding along them)
CONTACT_METHODS = ("tango+bev",)
# a bound beside them: the geodesic expert's waypoints (what the networks imitate), raw and
# through the same safety layer, on the main tasks' episodes
BOUND_METHODS = ("expert", "expert+bev")
PAPER_EXPERIMENTS = ("main", "opposite", "noise", "ablation")  # the bench's default
EXPERIMENTS = (*PAPER_EXPERIMENTS, "contact", "bound")
BESIDE_MAIN = {"contact": CONTACT_METHODS, "bound": BOUND_METHODS}  # on the main episodes
# the bench's default episodes per scene and task: the paper's 3 for main and Opposite (108
# per cell over the 36 evaluation scenes), 1 for the intent-noise sweep and the ablation (36)
BENCH_EPISODES = "3,noise=1,ablation=1"
# a realisation's start heading is turned by at most this (degrees): see `realized`
REALIZATION_DEG = 0.01


@dataclass(frozen=True)
class Job:
    experiment: str
    method: str
    scene_seed: int
    task: str  # the task whose episode (and teach route) is used
    index: int = 0
    heading_offset_deg: float = 0.0  # opposite: magnitude; the sign is drawn per episode
    noise_deg: float = 0.0  # noise: alpha; the bias is drawn per episode

    @property
    def key(self) -> str:
        return (
            f"{self.experiment}|{self.method}|{self.scene_seed}|{self.task}|{self.index}|"
            f"{self.heading_offset_deg:g}|{self.noise_deg:g}"
        )

    @classmethod
    def from_key(cls, key: str) -> Job:
        """The job a result row's `key` names (the inverse of `key`)."""
        exp, method, seed, task, index, offset, noise = key.split("|")
        return cls(exp, method, int(seed), task, int(index), float(offset), float(noise))

    @property
    def run_key(self) -> str:
        """What the episode's run depends on: jobs of other experiments with the same run key
        drive the same method from the same start with the same intent, step for step (the
        Opposite variant at 0 deg, intent noise at 0 deg and the ablation's full method are
        the main experiment's Imitate episodes), so the benchmark runs them once."""
        return run_key(self.key)

    def relabel(self, row: dict) -> dict:
        """`row`, made by a job with this job's run key, as this job's row: its key, experiment
        and labels, and `same_run_as` naming the row it repeats."""
        out = dict(row, key=self.key, experiment=self.experiment, noise_deg=self.noise_deg)
        if "episode_id" in row:  # error rows carry no episode
            task = "opposite" if self.experiment == "opposite" else self.task
            out |= {"task": task, "episode_id": f"{self.scene_seed}-{task}-{self.index}"}
        out["same_run_as"] = row.get("same_run_as", row["key"])
        return out

    def _rng(self) -> np.random.Generator:
        # seeded by the episode and the knob, not the method: every method sees the same draw
        knobs = f"{_knob_text(self.heading_offset_deg)}|{_knob_text(self.noise_deg)}"
        tag = f"{self.scene_seed}|{self.task}|{self.index}|{knobs}"
        return np.random.default_rng(zlib.crc32(tag.encode()))

    def variant(self, ep: Episode) -> tuple[Episode, float]:
        """(episode with this job's start heading, intent bias in degrees)."""
        rng = self._rng()
        sign = 1.0 if rng.random() < 0.5 else -1.0
        bias = float(rng.uniform(-self.noise_deg, self.noise_deg)) if self.noise_deg else 0.0
        if self.experiment == "opposite":
            ep = opposite_episode(ep, sign * self.heading_offset_deg)
        return ep, bias


def _knob_text(x: float) -> str:
    """A knob as the draw's seed reads it, the same whether it came as an int or a float (a
    job rebuilt by `Job.from_key` draws what the job that wrote the row drew): a non-zero whole
    number as an int ("180", as the benchmark's OPPOSITE_DEG and NOISE_DEG give it), zero as
    the defaults' "0.0", anything else as its float. Zero's draw moves nothing (no offset to
    sign, no bias to draw)."""
    x = float(x)
    if x == 0:
        return "0.0"
    return str(int(x)) if x.is_integer() else repr(x)


def realized(ep: Episode, realization: int) -> Episode:
    """`ep` as realisation `realization` of the benchmark draws it: 0, the episode itself;
    k >= 1, its start heading turned by an angle uniform in +-`REALIZATION_DEG`, drawn from
    the episode and k (the same for every method). Physically nothing (a point 2 m ahead
    moves by 0.35 mm), but the closed loop is chaotic: the turn changes every later frame
    and command in their last bits, and each trajectory becomes a fresh draw of how the
    episode can go. A setting chosen because of its rows on some episodes is measured
    without that choice's luck on another realisation of them."""
    if realization < 0:
        raise ValueError(f"realization={realization!r}: 0 (the episodes) or a draw k >= 1")
    if realization == 0:
        return ep
    tag = f"{ep.episode_id}|{ep.heading_offset_deg:g}|realization {realization}"
    turn = np.random.default_rng(zlib.crc32(tag.encode())).uniform(-1.0, 1.0)
    return dataclasses.replace(ep, start_pose=turned_start(ep, REALIZATION_DEG * turn))


def run_key(key: str) -> str:
    """The run key of a job key (`Job.key`, as result rows carry it): all but the experiment."""
    return key.split("|", 1)[1]


def parse_episodes(spec: str) -> dict[str, int]:
    """`--episodes`: a count for every experiment (`3`), or a count and per-experiment ones
    (`3,noise=1,ablation=1`); returns {experiment: count}, with "*" for the others."""
    out: dict[str, int] = {}
    for part in (p.strip() for p in spec.split(",")):
        name, _, count = part.rpartition("=")
        name = name.strip() or "*"
        if name != "*" and name not in EXPERIMENTS:
            raise ValueError(
                f"unknown experiment {name!r} in episodes {spec!r}; choose from {EXPERIMENTS}"
            )
        if name in out:
            raise ValueError(f"episodes {spec!r} names {name!r} twice")
        try:
            out[name] = int(count)
        except ValueError:
            raise ValueError(
                f"episodes {spec!r}: {count.strip()!r} is not a whole number"
            ) from None
    if "*" not in out:
        raise ValueError(
            f"episodes {spec!r} gives no count for the other experiments; e.g. 3,{spec}"
        )
    return out


def jobs(
    experiments: tuple[str, ...],
    seeds: list[int],
    methods: tuple[str, ...] | None = None,
    episodes: int | dict[str, int] = 1,
) -> list[Job]:
    """Every job of the named experiments over `seeds`, `episodes` per scene and task (the
    paper runs 3), one count for all or {experiment: count} with "*" for the rest
    (`parse_episodes`); `methods` filters (smoke runs)."""
    per = {"*": episodes} if isinstance(episodes, int) else episodes
    counts = {exp: per.get(exp, per.get("*", 1)) for exp in experiments}
    for exp, n in counts.items():
        if n < 1:
            raise ValueError(f"episodes per scene must be >= 1, got {n} for {exp}")
    out: list[Job] = []
    for seed in seeds:
        for exp in experiments:
            out += _jobs_of(exp, seed, counts[exp])
    if methods:
        out = [j for j in out if j.method in methods]
    return out


def _jobs_of(exp: str, seed: int, episodes: int) -> list[Job]:
    out: list[Job] = []
    for i in range(episodes):
        if exp == "main" or exp in BESIDE_MAIN:  # the same episodes, other methods
            methods = MAIN_METHODS if exp == "main" else BESIDE_MAIN[exp]
            out += [Job(exp, m, seed, t, i) for t in MAIN_TASKS for m in methods]
        elif exp == "opposite":
            out += [
                Job(exp, m, seed, "imitate", i, heading_offset_deg=o)
                for o in OPPOSITE_DEG
                for m in MAIN_METHODS
            ]
        elif exp == "noise":
            out += [
                Job(exp, m, seed, "imitate", i, noise_deg=a)
                for a in NOISE_DEG
                for m in NOISE_METHODS
            ]
        elif exp == "ablation":
            out += [Job(exp, m, seed, "imitate", i) for m in ABLATION_METHODS]
        else:
            raise ValueError(f"unknown experiment {exp!r}; choose from {EXPERIMENTS}")
    return out
