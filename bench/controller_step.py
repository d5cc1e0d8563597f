"""Time per control step of the robot controller (lorm.controller) on one CPU core.

One step is ``Controller.step(obs)``: the network on one observation (onnxruntime with one
intra-op thread, or the numpy fallback), Eq. 18 and the phase update; the robot needs one every
32 ms. The observations are those of a real episode (the policy walking in the env, recorded
before the timing, not timed), replayed in order so that the phase check holds. The process is
pinned to one core and numpy's BLAS to one thread. Each backend's number is the median over
--steps timed steps after --warmup untimed ones; p99 and max are printed too. The last line
printed is one JSON object.

Usage:  PYTHONPATH=src python bench/controller_step.py [--onnx OUT.onnx] [--steps 20000]
(default: exports the shipped fast-plain policy to a temporary folder first)
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lorm.controller import Controller  # noqa: E402
from lorm.robot.constants import CONTROL_DT  # noqa: E402
from lorm.utils import cpu_model  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least  # noqa: E402

BACKENDS = ("onnxruntime", "numpy")


def record_episode(onnx_path: Path, steps: int) -> np.ndarray:
    """(steps, obs_dim) observations of the exported policy walking from phase 0 (FSI, no
    noise); fewer if it falls."""
    from lorm.envs.config import config_from_dict
    from lorm.envs.core import LormBatch

    ctrl = Controller(onnx_path, backend="numpy")
    cfg = config_from_dict(ctrl.meta["env_config"])
    cfg = dataclasses.replace(cfg, action_noise_std=0.0, init="fsi", seed=0,
                              max_episode_steps=steps)  # fmt: skip
    sim = LormBatch(cfg, num_envs=1, nthread=1)
    obs = sim.reset()
    rows = []
    for _ in range(steps):
        rows.append(obs[0].copy())
        obs, _, terminated, _, _ = sim.step(ctrl.actions(obs))
        if terminated[0]:
            break
    return np.array(rows)


def time_backend(onnx_path: Path, backend: str, episode: np.ndarray, steps: int, warmup: int):
    """Per-step times [ms] of ``steps`` timed calls of Controller.step over the episode."""
    ctrl = Controller(onnx_path, backend=backend, threads=1)
    times = np.empty(steps)
    clock = time.perf_counter_ns
    k = 0
    for i in range(warmup + steps):
        if k == len(episode):
            k = 0
        if k == 0:
            ctrl.reset(0)
        obs = episode[k]
        t0 = clock()
        ctrl.step(obs)
        t1 = clock()
        if i >= warmup:
            times[i - warmup] = (t1 - t0) / 1e6
        k += 1
    return times


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--onnx", help="exported policy (default: export fast-plain first)")
    parser.add_argument("--steps", type=int, default=20000, help="timed steps per backend")
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--episode", type=int, default=1440, help="steps of the recorded episode")
    parser.add_argument("--core", type=int, help="CPU core to pin to (default: the first allowed)")
    args = parser.parse_args(argv)
    at_least(parser, args, steps=1, warmup=0, episode=1)
    if args.onnx is not None and not Path(args.onnx).is_file():
        parser.error(f"--onnx: no such file {args.onnx!r} (an ONNX file written by lorm export)")

    pinned = hasattr(os, "sched_setaffinity")
    allowed = os.sched_getaffinity(0) if pinned else None
    if pinned and args.core is not None and args.core not in allowed:
        parser.error(f"--core {args.core}: not a core this process may run on; allowed: "
                     f"{', '.join(map(str, sorted(allowed)))}")  # fmt: skip
    core = (args.core if args.core is not None else min(allowed)) if pinned else None
    try:
        if pinned:
            os.sched_setaffinity(0, {core})
        summary = _run(args, core)
    finally:
        if pinned:
            os.sched_setaffinity(0, allowed)
    print(json.dumps(summary))
    return summary


def _run(args, core: int | None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        if args.onnx:
            onnx_path = Path(args.onnx)
        else:
            from lorm.export_onnx import export_onnx
            from lorm.policies import load_policy

            onnx_path = Path(tmp) / "fast-plain.onnx"
            export_onnx(load_policy("fast-plain"), onnx_path)
        episode = record_episode(onnx_path, args.episode)
        summary = {
            "policy": onnx_path.name,
            "cpu": cpu_model(),
            "core": core,
            "steps": args.steps,
            "budget_ms": CONTROL_DT * 1000,
        }
        for backend in BACKENDS:
            t = time_backend(onnx_path, backend, episode, args.steps, args.warmup)
            med, p99, worst = np.median(t), np.percentile(t, 99), t.max()
            print(f"{backend:12s} median {med:.4f} ms  p99 {p99:.4f} ms  max {worst:.3f} ms "
                  f"per step over {args.steps} steps ({CONTROL_DT * 1000:.0f} ms budget)")  # fmt: skip
            summary[f"{backend}_ms_median"] = round(float(med), 5)
            summary[f"{backend}_ms_p99"] = round(float(p99), 5)
            summary[f"{backend}_ms_max"] = round(float(worst), 4)
    return summary


if __name__ == "__main__":
    main()
