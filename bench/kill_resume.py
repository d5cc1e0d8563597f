"""Kill -9 training at random moments and resume it with ``--resume`` alone (issue 13).

For each of ``--runs`` trainings (a tiny run: 8 simulations, checkpoint every 1024 samples, 8192
samples in all): start ``lorm train``, SIGKILL it at a random moment of its training (uniform over
its updates, from the end of its first rollout to its last learning-curve row: k rows, then a
uniform fraction of the time an update of this run takes, so that the kills spread over training
whatever the machine's load), resume with
``lorm train --out RUN --resume`` until it finishes, and check that it reaches the total, lost at
most one checkpoint interval of samples, and how its final policy compares with an uninterrupted run
of the same seed (max abs difference of the policy parameters). Lost samples: the last learning
curve row before the kill minus the checkpoint resumed from (a rollout is 1024 samples, so up to one
interval plus the rollout in progress).

    python bench/kill_resume.py --runs 20

Prints one line per run and, last, one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lorm.policies import load_policy
from lorm.run_folder import latest_checkpoint, policy_path, read_progress

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_args import at_least  # noqa: E402

ARGS = ["--num-envs", "8", "--checkpoint-every", "1024", "--max-episode-steps", "100",
        "--total-steps", "8192", "--quiet", "--seed", "1"]  # fmt: skip


def _train(run: Path, *extra: str, timeout: float | None = None) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "lorm.cli", "train", "--out", str(run), *extra]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    return subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _params(path: Path) -> np.ndarray:
    policy = load_policy(path)
    return np.concatenate([p.detach().numpy().ravel() for p in policy.model.policy.parameters()])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill times")
    args = ap.parse_args(argv)
    at_least(ap, args, runs=1, seed=0)
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="kill-resume-"))
    start = time.perf_counter()
    ref = root / "uninterrupted"
    proc = _train(ref, *ARGS)
    assert proc.wait() == 0, proc.stderr.read().decode()
    reference = _params(policy_path(ref))
    curve = read_progress(ref)
    update_s = (curve[-1]["wall_s"] - curve[0]["wall_s"]) / (len(curve) - 1)  # one update
    rows = []
    for k in range(args.runs):
        run = root / f"run{k}"
        proc = _train(run, *ARGS)
        at = rng.uniform(0.0, len(curve) - 1)  # [updates] after the first row
        whole, frac = int(at), at - int(at)
        while len(read_progress(run)) < whole + 1 and proc.poll() is None:
            time.sleep(0.05)
        started = time.perf_counter()
        done = read_progress(run)
        if len(done) >= 2:  # this run's own pace
            update_s = (done[-1]["wall_s"] - done[0]["wall_s"]) / (len(done) - 1)
        time.sleep(frac * update_s)
        delay = whole + (time.perf_counter() - started) / max(update_s, 1e-9)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        killed = latest_checkpoint(run)
        killed_steps = killed[0] if killed else 0
        done = read_progress(run)
        lost = (done[-1]["steps"] if done else 0) - killed_steps  # samples past the checkpoint
        resumes = 0
        while True:
            resumes += 1
            extra = ["--resume", "--quiet"] if killed else ARGS
            rc = _train(run, *extra).wait()
            if rc == 0:
                break
            assert resumes < 5, f"run {k}: resume failed {resumes} times"
        final = latest_checkpoint(run)[0]
        diff = float(np.abs(_params(policy_path(run)) - reference).max())
        row = {"run": k, "killed_after_updates": round(delay, 2), "checkpoint_at_kill": killed_steps,
               "lost_samples": lost, "lost_within_interval": lost <= 1024 + 1024,
               "final_steps": final, "resumes": resumes, "reached_total": final >= 8192,
               "max_param_diff_vs_uninterrupted": diff}  # fmt: skip
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(json.dumps({
        "runs": len(rows), "all_reached_total": all(r["reached_total"] for r in rows),
        "max_lost_samples": max(r["lost_samples"] for r in rows),
        "identical_to_uninterrupted": sum(r["max_param_diff_vs_uninterrupted"] == 0 for r in rows),
        "killed_before_first_checkpoint": sum(r["checkpoint_at_kill"] == 0 for r in rows),
        "wall_s": round(time.perf_counter() - start, 1),
    }))  # fmt: skip


if __name__ == "__main__":
    main()
