"""What one PPO update costs with training's Adam (torch's foreach kernels) against torch's default.

Training builds its optimizer with ``lorm.training.train.ADAM_KWARGS`` (``foreach=True``: Adam's
arithmetic over all parameter tensors in a few calls) where torch's CPU default updates one tensor
at a time. Both do the same arithmetic element by element; this bench shows it and times it:

1. Two models of the preset (``lorm.training.train.new_model``, same seed), one per optimizer, each
   on its own batched env of the time-to-speed task (task fast on plain, action noise 0.01), learn
   --updates updates; their parameters are then compared bit for bit (``same_parameters``).
2. Each model's ``train()`` (one PPO update: n_epochs passes over its last rollout in minibatches)
   is timed in turn, --rounds rounds, with the preset's ``update_threads`` torch threads, as in
   training. Each case's number is its median over rounds; ``ratio`` is the median over rounds of
   default / foreach (above 1: foreach is faster).

    PYTHONPATH=src python bench/ppo_update.py [--preset tuned] [--updates 4] [--rounds 20]

The last line printed is one JSON object: seconds_per_update per case, ratio, same_parameters, the
preset's samples and gradient steps per update, and the settings.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import torch

from lorm.envs.config import LormConfig
from lorm.training import get_preset
from lorm.training.presets import PRESETS
from lorm.training.train import ADAM_KWARGS, make_vec_env, new_model
from lorm.utils import cpu_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_throughput import check_timing_args  # noqa: E402

CASES = {"foreach": ADAM_KWARGS, "default": {"foreach": False}}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="tuned", choices=list(PRESETS),
                        help="training preset (default tuned: 256-sample minibatches)")  # fmt: skip
    parser.add_argument("--updates", type=int, default=4, help="updates learned before timing")
    parser.add_argument("--rounds", type=int, default=20, help="timed updates per case")
    args = parser.parse_args(argv)
    check_timing_args(parser, args, ("updates", "rounds"))

    cfg = get_preset(args.preset, seed=0)
    env_cfg = LormConfig(task="fast", action_noise_std=0.01)
    torch.set_num_threads(cfg.torch_threads)
    models = {}
    for name, adam in CASES.items():
        model = new_model(make_vec_env(env_cfg, cfg), cfg, adam=adam)
        model.learn(total_timesteps=args.updates * cfg.num_envs * cfg.n_steps)
        models[name] = model
    params = [m.policy.state_dict() for m in models.values()]
    same = all(torch.equal(params[0][k], params[1][k]) for k in params[0])

    torch.set_num_threads(cfg.update_threads)
    seconds: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            start = time.perf_counter()
            model.train()
            seconds[name].append(time.perf_counter() - start)
    ratios = [d / f for d, f in zip(seconds["default"], seconds["foreach"], strict=True)]
    samples = cfg.num_envs * cfg.n_steps
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    for name, values in seconds.items():
        print(f"{name:8s} {statistics.median(values) * 1e3:8.1f} ms per update")
    print(json.dumps({
        "seconds_per_update": {n: round(statistics.median(v), 5) for n, v in seconds.items()},
        "ratio": round(statistics.median(ratios), 3),
        "same_parameters": same,
        "samples_per_update": samples,
        "gradient_steps_per_update": cfg.n_epochs * samples // cfg.batch_size,
        "preset": args.preset, "updates": args.updates, "rounds": args.rounds,
        "update_threads": cfg.update_threads, "cpu": cpu_model(), "load_average_1min": load,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
