"""How far apart two evaluations of one policy walk when only the arithmetic of its forward pass
differs (issue 15's "distance within 1e-4 m" between ``lorm eval f.onnx`` and ``lorm eval POLICY``).

Runs the same policy and episode (same seed, same physics) through four forward passes of the same
weights: SB3's own (float32 torch, what ``lorm eval POLICY`` uses), numpy in float32 (the
controller's fallback), and torch and numpy both in float64 (weights widened, normalisation and
every layer in float64). If float64 brought two implementations together, an export in float64
could meet the target; the forward distances say whether it does.

    PYTHONPATH=src python bench/precision_divergence.py                 # fast-plain, seeds 0 1 3
    PYTHONPATH=src python bench/precision_divergence.py --steps 20 --seeds 0

Last line: one JSON object, the forward distance [m] of each pass per seed, the seeds where it
fell, and the largest difference between the two float64 passes and between the two float32 ones.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least, policy_option  # noqa: E402


def forward_passes(policy) -> dict:
    """Name -> ``f(obs) -> actions`` for the four forward passes of ``policy``'s actor."""
    import torch

    from lorm.controller import numpy_forward
    from lorm.export_onnx import actor_layers, weight_arrays

    space = policy.model.action_space
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    wide = [(w.astype(np.float64), b.astype(np.float64), a) for w, b, a in actor_layers(policy)]
    wide_t = [(torch.tensor(w), torch.tensor(b), a) for w, b, a in wide]
    arrays, activations = weight_arrays(policy)

    def act(x, a, tanh):
        return tanh(x) if a == "tanh" else (x * (x > 0) if a == "relu" else x)

    def numpy64(obs):
        x = policy.normalise(obs)
        for w, b, a in wide:
            x = act(x @ w.T + b, a, np.tanh)
        return np.minimum(np.maximum(x, low), high)

    def torch64(obs):
        x = torch.as_tensor(policy.normalise(obs))
        with torch.no_grad():
            for w, b, a in wide_t:
                x = act(torch.nn.functional.linear(x, w, b), a, torch.tanh)
        return np.minimum(np.maximum(x.numpy(), low), high)

    return {
        "torch32 (lorm eval POLICY)": policy,
        "numpy32": lambda obs: numpy_forward(arrays, activations, obs),
        "torch64": torch64,
        "numpy64": numpy64,
    }


def main(argv=None) -> dict:
    import torch

    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import evaluation_config, run_episode

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="fast-plain")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 3])
    ap.add_argument("--steps", type=int, default=1440)
    args = ap.parse_args(argv)
    at_least(ap, args, seeds=0, steps=1)
    policy = policy_option(ap, "--policy", args.policy)
    torch.set_num_threads(1)
    passes = forward_passes(policy)
    cfg = evaluation_config(policy.env_config)
    start = time.perf_counter()
    distances: dict[str, dict[str, float]] = {name: {} for name in passes}
    falls: dict[str, list[int]] = {name: [] for name in passes}
    for seed in args.seeds:
        for name, f in passes.items():
            rollout, _ = run_episode(f, cfg, steps=args.steps, seed=seed, label=name)
            metrics = compute_metrics(rollout)
            distances[name][str(seed)] = metrics["forward_distance_m"]
            if metrics["fell"]:
                falls[name].append(seed)
        print(f"seed {seed}: " + ", ".join(
            f"{n} {d[str(seed)]:.4f} m" + (" (fell)" if seed in falls[n] else "")
            for n, d in distances.items()), flush=True)  # fmt: skip

    def gap(a, b):
        return max(abs(distances[a][s] - distances[b][s]) for s in distances[a])

    summary = {
        "policy": args.policy, "seeds": args.seeds, "steps": args.steps,
        "forward_distance_m": distances, "fell_seeds": falls,
        "max_diff_float64_m": gap("torch64", "numpy64"),
        "max_diff_float32_m": gap("torch32 (lorm eval POLICY)", "numpy32"),
        "wall_s": round(time.perf_counter() - start, 1),
    }  # fmt: skip
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
