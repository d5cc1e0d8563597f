"""``lorm demo``: the shipped fast-walking policy against the reference gait, side by side.

Evaluates the reference gait (the traditional engine, open loop) and the shipped policy for 1440
control steps (46 s) on the policy's own ground (its evaluation config,
:func:`lorm.evaluation.runner.evaluation_config`; plain for ``fast-plain``), prints the paper's
metrics side by side with the speed-up, and writes the plots (paper Figs. 13, 14, 20) and an MP4
of both into one output folder. The policy walks one episode, seed :data:`DEMO_SEED`; the table is
followed by a note of how that relates to the published numbers (:func:`seed_note`: a mean over
ten held-out seeds).
"""

from __future__ import annotations

import json
import sys
import textwrap
import time
from pathlib import Path

from tqdm import tqdm

from lorm.evaluation.engine import evaluate_engine
from lorm.evaluation.metrics import compute_metrics, format_table
from lorm.evaluation.runner import evaluation_config, run_episode
from lorm.evaluation.text import commanded, format_command
from lorm.policies import load_policy, resolve_policy_path, shipped_policies
from lorm.robot.model import build_model
from lorm.terrain import TerrainConfig
from lorm.utils import atomic_write_text

DEFAULT_POLICY = "fast-plain"
DEMO_SEED = 0  # the one episode's seed (start state), as `lorm eval POLICY` (its default --seed)
# Where the published numbers come from: README.md and docs/RESULTS.md report each shipped policy
# as the mean over ten held-out evaluation seeds (bench/evaluate_policies.py --seeds 10
# --first-seed 10: seeds 10-19), never the seeds that selected it; the demo shows one episode.
RESULTS_SEEDS = range(10, 20)


def seed_note(policy: str, steps: int, shipped: bool = True) -> str:
    """What the demo's one episode is, against the published numbers (``shipped``: ``policy`` is
    a shipped name): a reader comparing it with the README sees one seed against a ten-seed
    mean, and one episode differs from the mean by the spread between seeds."""
    one = (
        f"One episode of {steps} steps at seed {DEMO_SEED} (lorm eval {policy} --seed {DEMO_SEED})."
    )
    if not shipped:
        return one
    first, last = RESULTS_SEEDS[0], RESULTS_SEEDS[-1]
    return (
        f"{one} README.md and docs/RESULTS.md give the mean over {len(RESULTS_SEEDS)} held-out "
        f"seeds, {first}-{last} (python bench/evaluate_policies.py --policies {policy} --seeds "
        f"{len(RESULTS_SEEDS)} --first-seed {first}), so this episode's numbers differ from "
        "theirs by the spread between seeds."
    )


def run_demo(
    out: Path, steps: int = 1440, video: bool = True, policy: str = DEFAULT_POLICY
) -> dict:
    out = Path(out)
    t0 = time.time()
    try:
        resolve_policy_path(policy)
        have_policy = True
    except FileNotFoundError:
        have_policy = False
    pol = load_policy(policy) if have_policy else None
    # The policy's own ground, as it is evaluated everywhere (the reference walks on it too).
    env_cfg = evaluation_config(pol.env_config) if pol is not None else None
    ground = env_cfg.terrain if env_cfg is not None else TerrainConfig("plain")
    servo = env_cfg.servo if env_cfg is not None else "webots"
    out.mkdir(parents=True, exist_ok=True)
    stages = 2 * steps if have_policy else steps
    results: dict[str, dict] = {}
    rollouts = {}
    with tqdm(
        total=stages,
        desc="walking",
        unit="step",
        file=sys.stderr,
        dynamic_ncols=True,
        disable=not sys.stderr.isatty(),  # a bar only on a terminal
    ) as bar:
        bar.set_description("reference gait")
        rollouts["reference"] = evaluate_engine(
            ground, steps=steps, servo=servo, progress=lambda k: bar.update(1)
        )
        bar.update(steps - bar.n)  # a fall ends the episode early
        results["reference"] = compute_metrics(rollouts["reference"])
        if pol is not None:
            bar.set_description(f"policy {pol.name}")
            rollout, _ = run_episode(
                pol, env_cfg, steps=steps, seed=DEMO_SEED, label=pol.name,
                progress=lambda k: bar.update(1), speed_loop=pol.speed_loop,
            )  # fmt: skip
            rollouts[pol.name] = rollout
            results[pol.name] = compute_metrics(rollout)
    print()
    print(format_table(results))
    if pol is not None and commanded(results[pol.name]):  # what the policy was asked, what it did
        print(f"\n{pol.name} (commanded):\n" + format_command(results[pol.name]))
    if have_policy:
        shipped = str(policy) in shipped_policies()
        print("\n" + textwrap.fill(seed_note(str(policy), steps, shipped), 100))
    if not have_policy:
        print(
            f"\n(no policy {policy!r} is shipped with this installation; showing the reference gait only)"
        )

    from lorm.viz.plots import write_all_plots

    model, terrain = build_model(ground, servo)
    written = []
    for name, rollout in rollouts.items():
        written += write_all_plots(
            rollout, out, terrain_height_fn=terrain.profile, prefix=f"{name}_"
        )
    if video:
        from lorm.viz.video import write_video

        for name, rollout in tqdm(
            rollouts.items(),
            desc="video",
            file=sys.stderr,
            dynamic_ncols=True,
            disable=not sys.stderr.isatty(),
        ):
            written.append(
                write_video(
                    model, rollout.qpos, out / f"{name}.mp4", fps=1 / rollout.control_dt, max_fps=16
                )
            )
    atomic_write_text(out / "metrics.json", json.dumps(results, indent=2))
    print(f"\nwrote {len(written) + 1} files to {out}/ in {time.time() - t0:.0f} s:")
    for path in [*written, out / "metrics.json"]:
        print(f"  {path}")
    return results
