"""Controller benchmark: costmap build, network inference at batch 1 (p50/p99), training samples/s.

    .venv/bin/python bench/controller.py [--weights weights/v2/intentreact.pt] [--threads 2]

Inputs are real-shaped (a 60x80 instance image with ~12 instances); target costmap +
inference <= 5 ms p50 on 2 cores.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from services.controller.costmap import build_costmap
from services.controller.model import ModelConfig, WaypointNet, frozen, load_checkpoint
from training.dataset import TensorData
from training.synthetic import make_synthetic


def percentiles(ts: list[float]) -> tuple[float, float]:
    a = np.array(ts) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def frame(rng: np.random.Generator) -> tuple[np.ndarray, list[int], list[float]]:
    inst = np.ones((60, 80), np.int32)
    ids = list(range(10, 22))
    for i in ids:
        r, c = rng.integers(0, 50), rng.integers(0, 70)
        inst[r : r + 10, c : c + 10] = i
    return inst, ids, list(rng.uniform(0, 20, len(ids)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--weights", type=Path, default=Path("weights/v2/intentreact.pt"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=300)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)

    if args.weights.is_file():
        model, name = load_checkpoint(args.weights).build(), str(args.weights)
    else:
        model, name = (
            WaypointNet(ModelConfig(conditioning="film")).eval(),
            "untrained width-32 film",
        )
    inst, ids, dist = frame(rng)
    net = frozen(model)  # what the controller runs
    cm_t, inf_t, both_t, eager_t = [], [], [], []
    z, rem = torch.tensor([[0.0, 1.0]]), torch.tensor([5.0])
    with torch.inference_mode():
        for i in range(args.iters + 20):
            t0 = time.perf_counter()
            cmap = build_costmap(inst, ids, dist, 1000.0)
            t1 = time.perf_counter()
            x = torch.from_numpy(cmap)[None]
            out = net(x, z, rem)
            t2 = time.perf_counter()
            ref = model(x, z, rem)  # the module itself, interleaved: same load for both
            t3 = time.perf_counter()
            if not torch.equal(out, ref):
                raise SystemExit("the frozen network's waypoints differ from the module's")
            if i >= 20:  # warm-up excluded
                cm_t.append(t1 - t0)
                inf_t.append(t2 - t1)
                both_t.append(t2 - t0)
                eager_t.append(t3 - t2)
    rows = (
        ("costmap", cm_t),
        ("inference", inf_t),
        ("costmap+inference", both_t),
        ("inference, module", eager_t),
    )
    for label, ts in rows:
        p50, p99 = percentiles(ts)
        print(
            f"{label:18s} p50={p50:.3f} ms p99={p99:.3f} ms  ({name}, batch 1, {args.threads} threads)"
        )
    ratio = percentiles(eager_t)[0] / percentiles(inf_t)[0]
    print(f"frozen network: {ratio:.2f}x faster than the module (p50), same waypoints bit for bit")

    cfg = model.cfg
    train_model = WaypointNet(cfg)
    data = TensorData(make_synthetic(1024, seed=1))
    opt = torch.optim.Adam(train_model.parameters(), lr=7e-4)
    gen = torch.Generator().manual_seed(0)
    n_steps, batch = 12, 128
    for step in range(n_steps + 2):
        if step == 2:
            t0 = time.perf_counter()
        cmap, intent, r, wp = data.batch(torch.randint(0, len(data), (batch,), generator=gen))
        loss = torch.mean((train_model(cmap, intent, r) - wp) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
    sps = n_steps * batch / (time.perf_counter() - t0)
    print(
        f"training           {sps:.0f} samples/s (width {cfg.width}, batch {batch}, {args.threads} threads)"
    )


if __name__ == "__main__":
    main()
