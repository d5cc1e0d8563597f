"""Training samples/s of this working tree against another revision, on the shipped `walk`'s env.

Each round trains the same short fine-tuning once with each tree's code, one after the other (these
machines' cores drift by 20-30 % within a minute, so the two trees alternate and the ratio is the
median of the per-round ratios). The training is `examples/walk.toml` (stage 2 of the shipped
`walk`: every randomization term at full strength, pushes, five grounds mixed) started from the
shipped `walk` (``init_from = "walk"``, the same file in both trees when the revision ships it),
for --samples samples, in a fresh run folder each time, with one `lorm` process per run and the
same virtual environment for both. Each run reports its wall-clock split (rollout, of which the
env's step, and PPO update) from ``lorm.training.train.train(stats=...)``.

It also says whether the two trees trained the same networks: the sha256 of ``policy.pth`` in
each run's exported policy. For a change meant to make training faster without changing what it
computes, ``same_networks`` must be true.

    python bench/train_throughput.py [--against HEAD] [--samples 65536] [--rounds 3]

The revision is extracted with ``git archive`` into a temporary folder (nothing in the checkout
changes). The last line printed is one JSON object: samples_per_s of each tree (median over
rounds), ratio (this tree / the revision, median of per-round ratios), same_networks, and the
settings.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least  # noqa: E402
from env_throughput import machine_line  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# Run in a child process with the tree's src/ first on the path: train, print the split as JSON.
CHILD = """
import json, sys, time
from lorm.cli import read_config_file
from lorm.envs.config import config_from_dict
from lorm.training.presets import TrainConfig
from lorm.training.train import train
config_file, run_dir, samples = sys.argv[1], sys.argv[2], int(sys.argv[3])
d = read_config_file(config_file)
cfg = dict(d.get("train", {}), total_steps=samples, checkpoint_every=10**9, init_from="walk")
stats = {}
train(config_from_dict(d["env"]), TrainConfig(**cfg), run_dir, quiet=True, stats=stats)
print(json.dumps(stats))
"""


def revision(parser: argparse.ArgumentParser, rev: str) -> str:
    """The commit that ``rev`` names in this checkout, or one line saying it names none."""
    out = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}"],
        capture_output=True, text=True,
    )  # fmt: skip
    if out.returncode != 0:
        parser.error(f"--against {rev!r}: not a commit of this checkout ({ROOT})")
    return out.stdout.strip()


def extract(commit: str, into: Path) -> Path:
    """The commit's files (git archive) under ``into``."""
    into.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", commit], capture_output=True, check=True
    )
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def run(tree: Path, run_dir: Path, samples: int) -> dict:
    """One training with ``tree``'s code; its split [s] and the sha256 of its networks."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    config = tree / "examples" / "walk.toml"
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(config), str(run_dir), str(samples)],
        env=env, capture_output=True, text=True, cwd=tree,
    )  # fmt: skip
    if out.returncode != 0:
        sys.exit(f"train_throughput.py: training with {tree} failed:\n{out.stderr[-2000:]}")
    stats = json.loads(out.stdout.strip().splitlines()[-1])
    with zipfile.ZipFile(run_dir / "policy.zip") as z:
        stats["sha256"] = hashlib.sha256(z.read("policy.pth")).hexdigest()
    stats["samples_per_s"] = stats["steps"] / (stats["rollout"] + stats["update"])
    return stats


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", default="HEAD", help="git revision to compare (default HEAD)")
    parser.add_argument(
        "--samples", type=int, default=65536, help="samples per training (default 65536)"
    )
    parser.add_argument("--rounds", type=int, default=3, help="rounds (default 3)")
    args = parser.parse_args(argv)
    at_least(parser, args, samples=4096, rounds=1)  # one update of the fast preset at least
    commit = revision(parser, args.against)

    with tempfile.TemporaryDirectory(prefix="lorm-throughput-") as tmp:
        tmp = Path(tmp)
        trees = {"this tree": ROOT, args.against: extract(commit, tmp / "rev")}
        results: dict[str, list[dict]] = {name: [] for name in trees}
        print(machine_line(), flush=True)
        for r in range(args.rounds):
            for k, (name, tree) in enumerate(trees.items()):
                stats = run(tree, tmp / f"run-{r}-{k}", args.samples)
                results[name].append(stats)
                print(f"round {r + 1}: {name:12s} {stats['samples_per_s']:8.1f} samples/s "
                      f"(rollout {stats['rollout']:.1f} s, of which env step "
                      f"{stats['env_step']:.1f} s; update {stats['update']:.1f} s)", flush=True)  # fmt: skip

    this, rev = (np.array([s["samples_per_s"] for s in results[n]]) for n in trees)
    hashes = {s["sha256"] for stats in results.values() for s in stats}
    summary = {
        "samples_per_s": {
            n: round(float(np.median([s["samples_per_s"] for s in v])), 1)
            for n, v in results.items()
        },  # fmt: skip
        "ratio": round(float(np.median(this / rev)), 3),
        "same_networks": len(hashes) == 1,
        "against": args.against,
        "commit": commit,
        "samples": args.samples,
        "rounds": args.rounds,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
