"""``lorm export``: turn a checkpoint of a training run into a policy file, metadata written by code.

A run folder (``lorm train --out RUN``, format in :mod:`lorm.run_folder`) holds ``config.json``
(env and training settings, the training command), ``progress.csv`` (the learning curve with its
wall-clock) and ``checkpoints/<steps>/`` (``model.zip``, ``obs_norm.npz``). :func:`export_run`
picks one checkpoint, by its steps, the latest, or by a selection rule evaluated on *selection*
seeds, and writes ``OUT.zip`` and ``OUT.json``. Every field of the JSON comes from the run or from
this code:

=================  ==============================================================================
key                meaning
=================  ==============================================================================
env_config         the env settings the policy was trained with
obs_norm           observation normalisation (mean, var, clip) of the checkpoint
train              training settings (TrainConfig) and ``steps`` of the checkpoint
provenance         ``train_command`` (as run), ``export_command`` (this export, as run),
                   ``run_command`` (a command line that regenerates the run), ``train_git``
                   (commit and dirty flag at training), git ``commit`` and ``dirty`` at export, ``robot_checksum``, ``reference_sha256`` (the reference files the
                   env reads), ``train_wall_s`` and ``train_samples`` at the checkpoint, the
                   versions of the training environment; for a fine-tuning ``init_from``, the
                   policy it started from, and ``lineage`` (:func:`lineage`), the chain of
                   policies before it with how each was trained
selection          ``rule``, ``seeds``, ``candidates`` (steps) and each candidate's ``score``
description        one generated line: task, ground, randomization, steps
regression         one held-out episode (seed 7, 480 steps, own terrain) and its metrics, which
                   ``tests/test_shipped_policies.py`` re-runs: any change that breaks the policy
                   fails CI
=================  ==============================================================================

Selection rules (:data:`SELECTION_RULES`) score a checkpoint on the selection seeds, in the policy's
evaluation config (no noise, pushes or randomization), 1440 steps each; a fall scores 0:

- ``speed``: mean forward speed (task fast);
- ``tracking``: mean tracking accuracy at the trained target speed (task track);
- ``command-tracking``: mean tracking accuracy over the commands :data:`SELECTION_COMMANDS` on
  plain ground (task command);
- ``walk-conditions``: every row of issue 10's table (:mod:`lorm.evaluation.walk_conditions`:
  plain speeds, turns, side steps, slopes, uneven ground, pushes, a robot unlike the model, the
  commanded schedule), each with its own ground, pushes or robot: the fraction of rows met, ties
  ordered by the mean tracking accuracy (:func:`~lorm.evaluation.walk_conditions.walk_score`; task
  command). 22 episodes per seed against ``command-tracking``'s 4 (about a minute per checkpoint
  on 2 cores).

Report a selected policy on other seeds than those that selected it.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

from lorm.envs.config import LormConfig, config_from_dict
from lorm.policies import (
    Policy,
    checkpoint_metadata,
    load_checkpoint_policy,
    write_policy_files,
)
from lorm.run_folder import (
    MODEL,
    is_run,
    list_checkpoints,
    read_progress,
    read_run_config,
)
from lorm.utils import file_sha256

SELECTION_RULES = ("latest", "speed", "tracking", "command-tracking", "walk-conditions")
DEFAULT_SELECTION_SEEDS = (100, 101, 102)
SELECTION_COMMANDS = ((0.1, 0.0, 0.0), (0.3, 0.0, 0.0), (0.5, 0.0, 0.0), (0.2, 0.0, 0.3))


def git_state() -> dict:
    """Commit, dirty flag and the modified tracked files (up to 20) of the source tree lorm runs
    from (None outside a git checkout)."""
    src = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=src, capture_output=True, text=True, timeout=10
        )
        if commit.returncode != 0:
            return {"commit": None, "dirty": None}
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=src,
            capture_output=True, text=True, timeout=10,
        )  # fmt: skip
        changed = [line[3:] for line in status.stdout.splitlines() if line.strip()]
        return {
            "commit": commit.stdout.strip(),
            "dirty": bool(changed),
            "dirty_files": changed[:20],
        }
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def reference_files(cfg: LormConfig) -> list[Path]:
    """The reference files an env with ``cfg`` reads."""
    from lorm.reference.commanded import grid_path
    from lorm.reference.motion import reference_path

    files = [reference_path(cfg.servo)]
    if cfg.task == "command" and cfg.command.reference == "grid":
        files.append(grid_path(cfg.servo))
    return files


def _wall_at(run_dir: Path, steps: int) -> float | None:
    """Training wall-clock [s] of the run when it reached ``steps`` (its learning curve)."""
    rows = [r for r in read_progress(run_dir) if r["steps"] <= steps]
    return rows[-1]["wall_s"] if rows else None


def regenerate_command(run_config: dict) -> str:
    """A command line that trains the same run again: the recorded one, with the executable
    written as ``lorm``."""
    argv = list(run_config.get("command") or [])
    if argv:
        argv[0] = "lorm"
    return shlex.join(argv)


def lineage(init_from: dict | None, limit: int = 32) -> list[dict]:
    """The chain of policies a fine-tuning run started from, nearest first: each link is the run
    config's ``init_from`` record (``policy``, ``name``, ``steps``, ``sha256``) with ``found``
    (the file is there with that sha256) and, for a found file, how it was trained: from its own
    metadata's provenance (an exported file) or its run folder (a run's ``policy.zip``):
    ``run_command``, ``train_wall_s``, ``train_samples`` and the ``cpu``; then the link it started
    from. The chain stops at a policy trained from scratch, or at one not found (a shipped file
    since replaced, a run on another machine)."""
    chain: list[dict] = []
    entry = init_from
    while entry is not None and len(chain) < limit:
        path = Path(entry["policy"])
        link = {key: entry.get(key) for key in ("policy", "name", "steps", "sha256")}
        link["found"] = path.is_file() and file_sha256(path) == entry.get("sha256")
        chain.append(link)
        entry = None
        if not link["found"]:
            break
        meta_path, run_dir = path.with_suffix(".json"), path.parent
        prov = {}
        if meta_path.is_file():
            prov = json.loads(meta_path.read_text()).get("provenance") or {}
        if prov:
            link.update(run_command=prov.get("run_command"), train_wall_s=prov.get("train_wall_s"),
                        train_samples=prov.get("train_samples"),
                        cpu=(prov.get("versions") or {}).get("cpu"))  # fmt: skip
            entry = prov.get("init_from")
        elif is_run(run_dir):
            run_config = read_run_config(run_dir)
            link.update(run_command=regenerate_command(run_config),
                        train_wall_s=_wall_at(run_dir, int(link["steps"] or 0)),
                        train_samples=link["steps"],
                        cpu=(run_config.get("versions") or {}).get("cpu"))  # fmt: skip
            entry = run_config.get("init_from")
    return chain


def describe(cfg: LormConfig, steps: int, init_from: dict | None = None) -> str:
    """One line: the task, grounds, randomization and samples (a fine-tuning run's counted from
    the policy it started from, ``init_from`` of its run config)."""
    if cfg.task == "command":
        c = cfg.command
        what = (
            f"task command v_x {c.vx_range[0]:g}..{c.vx_range[1]:g} m/s, v_y "
            f"{c.vy_range[0]:g}..{c.vy_range[1]:g} m/s, w_z {c.wz_range[0]:g}..{c.wz_range[1]:g} "
            f"rad/s, {c.reference} reference"
        )
    elif cfg.task == "track":
        what = f"task track {cfg.target_speed:g} m/s"
    else:
        what = "task fast"
    rz = cfg.randomization
    ground = "+".join(t.name for t in rz.terrains) if rz.terrains else cfg.terrain.name
    extras = [f"on {ground}"]
    if cfg.observation == "robot":
        extras.insert(0, "seeing only the robot's encoders and IMU (a privileged critic)")
    if rz.model_terms:
        extras.append("randomized " + ", ".join(rz.model_terms))
    if rz.obs_noise:
        extras.append(f"observation noise x{rz.obs_noise:g}")
    if rz.latency_max:
        extras.append(f"latency up to {rz.latency_max:g} step")
    if cfg.pushes.enabled:
        p = cfg.pushes
        extras.append(f"pushes {p.force_x:g}/{p.force_y:g} N every {p.interval} steps")
    samples = f"{steps / 1e6:.2f}M steps"
    if init_from:
        from lorm.policies import SHIPPED_DIR

        start = (init_from.get("steps") or 0) / 1e6
        # a shipped policy by its name, any other file by its path as the run recorded it
        source = Path(init_from["policy"])
        source = init_from["name"] if source.parent == SHIPPED_DIR else source.as_posix()
        samples = f"fine-tuned {samples} from {source} ({start:.2f}M steps)"
    return f"{what}, " + ", ".join(extras) + f", {samples}"


def score_policy(
    policy: Policy, rule: str, seeds: tuple[int, ...], steps: int = 1440, speed_loop=None
) -> float:
    """The selection score of ``rule`` (see the module doc) on ``seeds``; ``speed_loop`` (a
    :class:`lorm.speed_loop.SpeedLoopConfig`, rule walk-conditions) scores the network in it."""
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import evaluation_config, run_episode

    if rule == "walk-conditions":
        from lorm.evaluation.walk_conditions import (
            evaluate_conditions,
            evaluate_schedule,
            walk_score,
        )

        schedule, _ = evaluate_schedule(policy, seeds, steps, speed_loop=speed_loop)
        rows = evaluate_conditions(policy, seeds, steps, speed_loop=speed_loop)
        return walk_score(rows, schedule)
    if speed_loop is not None:
        raise ValueError(f"rule {rule!r} scores the network alone; only walk-conditions "
                         "scores it in a speed loop")  # fmt: skip
    cfg = evaluation_config(policy.env_config)
    if rule == "command-tracking":
        configs = [
            evaluation_config(
                policy.env_config,
                command=dataclasses.replace(policy.env_config.command, fixed=c, schedule=()),
            )
            for c in SELECTION_COMMANDS
        ]
    else:
        configs = [cfg]
    scores = []
    for env_cfg in configs:
        for seed in seeds:
            rollout, _ = run_episode(policy, env_cfg, steps=steps, seed=seed, label=policy.name)
            m = compute_metrics(rollout)
            if m["fell"]:
                scores.append(0.0)
            elif rule == "speed":
                scores.append(m["mean_speed_mps"] or 0.0)
            else:
                scores.append(m["tracking_accuracy"] or 0.0)
    return float(np.mean(scores))


def check_rule(rule: str, cfg: LormConfig) -> None:
    valid = {"speed": "fast", "tracking": "track", "command-tracking": "command",
             "walk-conditions": "command"}  # fmt: skip
    if rule not in SELECTION_RULES:
        raise ValueError(f"--best {rule!r}: valid rules are {', '.join(SELECTION_RULES)}")
    if rule in valid and cfg.task != valid[rule]:
        raise ValueError(
            f"--best {rule}: this rule is for task {valid[rule]} runs; the run's task is {cfg.task}"
        )


def export_run(
    run_dir: Path | str,
    out: Path | str,
    steps: int | None = None,
    best: str | None = None,
    seeds: tuple[int, ...] = DEFAULT_SELECTION_SEEDS,
    candidates: int = 4,
    log=None,
    speed_loop=False,
) -> Path:
    """Write ``out`` (.zip) and its .json from a checkpoint of ``run_dir``: the one at ``steps``,
    the best of the last ``candidates`` by rule ``best``, or the latest. With ``speed_loop`` (task
    "command" only; True: :mod:`lorm.speed_loop`'s default loop, or a ``SpeedLoopConfig``) the
    file runs its network in that loop wherever it is evaluated, and rule walk-conditions picks its
    checkpoint in that loop (the others score the network alone). Returns ``out``."""
    run_dir, out = Path(run_dir), _policy_out(out)
    run_config = read_run_config(run_dir)
    env_cfg = config_from_dict(run_config["env"])
    ckpts = list_checkpoints(run_dir)
    if not ckpts:
        raise FileNotFoundError(f"{run_dir} has no complete checkpoint")
    rule = best or "latest"
    check_rule(rule, env_cfg)
    loop = _loop_entry(speed_loop, env_cfg)
    if steps is not None and best is not None:
        raise ValueError("give --steps or --best, not both")
    scores: dict[int, float] = {}
    from lorm.speed_loop import loop_from_metadata

    file_loop = loop_from_metadata({"speed_loop": loop})  # its regression episode runs in it
    scored_in = file_loop if rule == "walk-conditions" else None  # the others score it alone
    if steps is not None:
        if steps not in ckpts:
            raise ValueError(
                f"--steps {steps}: no such checkpoint in {run_dir}; have {sorted(ckpts)}"
            )
        chosen, rule = steps, f"steps={steps}"
    elif rule == "latest":
        chosen = max(ckpts)
    else:
        pool = sorted(ckpts)[-candidates:]
        for s in pool:
            scores[s] = score_policy(load_checkpoint_policy(ckpts[s]), rule, tuple(seeds),
                                     speed_loop=scored_in)  # fmt: skip
            if log is not None:
                log(f"checkpoint {s}: {rule} score {scores[s]:.4f} on seeds {list(seeds)}"
                    + (" in the speed loop" if scored_in is not None else ""))  # fmt: skip
        chosen = max(pool, key=lambda s: (scores[s], s))
    meta = checkpoint_metadata(ckpts[chosen], run_config, chosen)
    meta["provenance"] = {
        "train_command": run_config.get("command"),
        "train_git": run_config.get("git"),
        "run_command": regenerate_command(run_config),
        "export_command": _lorm_command(),
        **git_state(),
        "robot_checksum": _robot_checksum(env_cfg),
        "reference_sha256": {p.name: file_sha256(p) for p in reference_files(env_cfg)},
        "train_wall_s": _wall_at(run_dir, chosen),
        "train_samples": chosen,
        "init_from": run_config.get("init_from"),  # a fine-tuning run: the policy it started from
        "lineage": lineage(run_config.get("init_from")),  # and the chain before it
        "versions": run_config.get("versions"),
    }
    meta["selection"] = {
        "rule": rule,
        "seeds": list(seeds) if scores else [],
        "candidates": sorted(scores) if scores else [chosen],
        "scores": {str(k): v for k, v in scores.items()},
        "chosen_steps": chosen,
        "in_speed_loop": scored_in is not None and bool(scores),
    }
    meta["description"] = describe(env_cfg, chosen, run_config.get("init_from"))
    meta["regression"] = regression_record(load_checkpoint_policy(ckpts[chosen]), file_loop)
    meta["speed_loop"] = loop
    return write_policy_files(ckpts[chosen] / MODEL, out, meta)


def _policy_out(out: Path | str) -> Path:
    """``--out`` as a path; ``ValueError`` unless it names a policy file (.zip)."""
    out = Path(out)
    if out.suffix != ".zip":
        raise ValueError(f"--out {str(out)!r}: a policy file name must end in .zip")
    return out


def _lorm_command() -> str | None:
    """The ``lorm`` command line this process runs (recorded in a policy file's provenance)."""
    return shlex.join(["lorm", *sys.argv[1:]]) if sys.argv else None


def _loop_entry(speed_loop, env_cfg: LormConfig) -> dict | None:
    """A policy file's ``speed_loop`` entry: None for no loop (None, False), the default loop's
    settings for True, a :class:`lorm.speed_loop.SpeedLoopConfig`'s own."""
    from lorm.speed_loop import SpeedLoopConfig, require_command

    if speed_loop is None or speed_loop is False:
        return None
    require_command(env_cfg.task)
    if not isinstance(speed_loop, SpeedLoopConfig):
        speed_loop = SpeedLoopConfig()
    return dataclasses.asdict(speed_loop)


def rewrite_policy(
    source: Path | str,
    out: Path | str,
    speed_loop: bool | None = None,
    settings: dict | None = None,
) -> Path:
    """Write the policy file ``source`` (a path or shipped name) again as ``out`` (.zip): the same
    network and metadata, with its loop set (``speed_loop`` True: the default loop, False: none,
    None: its own; ``settings``, {name: value} of :class:`lorm.speed_loop.SpeedLoopConfig`:
    its own loop, else the default one, with those changed) and the command recorded under
    ``provenance.rewrite_command``."""
    from lorm.policies import load_policy, resolve_policy_path
    from lorm.speed_loop import chosen_loop

    out = _policy_out(out)
    path = resolve_policy_path(source)
    if path.is_dir() or path.suffix != ".zip":
        raise ValueError("a policy file (NAME.zip, or a shipped name) is written again, not "
                         f"{path}")  # fmt: skip
    policy = load_policy(path)  # a damaged file fails here, before anything is written
    meta = dict(policy.meta)
    if settings:
        loop = chosen_loop(speed_loop, policy.speed_loop, settings)
        meta["speed_loop"] = _loop_entry(loop, policy.env_config)
    elif speed_loop is not None:
        meta["speed_loop"] = _loop_entry(speed_loop, policy.env_config)
    meta["provenance"] = dict(meta.get("provenance") or {}, rewrite_command=_lorm_command())
    if meta.get("speed_loop") != policy.meta.get("speed_loop"):  # the episode runs in the new loop
        from lorm.speed_loop import loop_from_metadata

        meta["regression"] = regression_record(policy, loop_from_metadata(meta))
    return write_policy_files(path, out, meta)


REGRESSION_SEED = 7  # neither a selection seed nor a reported one
REGRESSION_STEPS = 480
REGRESSION_KEYS = ("forward_distance_m", "max_lateral_deviation_m", "max_heading_deviation_deg",
                   "fell")  # fmt: skip


def regression_config(trained: LormConfig) -> LormConfig:
    """The regression episode's config: the policy's evaluation config, on its own terrain (the
    config's terrain for a policy trained on a mix), with the default command for task command."""
    from lorm.evaluation.runner import evaluation_config

    return evaluation_config(trained)


OWN_LOOP = "own"  # regression_record(speed_loop=...): the loop the policy's own file names


def regression_record(policy: Policy, speed_loop=OWN_LOOP) -> dict:
    """Run the regression episode and return what the policy's metadata records of it: in the
    policy's own speed loop (``speed_loop``: or this :class:`lorm.speed_loop.SpeedLoopConfig`, or
    None for the network alone), as the file runs wherever it is evaluated."""
    from lorm.evaluation.metrics import compute_metrics
    from lorm.evaluation.runner import run_episode
    from lorm.utils import cpu_model

    cfg = regression_config(policy.env_config)
    loop = policy.speed_loop if speed_loop == OWN_LOOP else speed_loop
    rollout, _ = run_episode(policy, cfg, REGRESSION_STEPS, REGRESSION_SEED, policy.name,
                             speed_loop=loop)  # fmt: skip
    m = compute_metrics(rollout)
    return {
        "seed": REGRESSION_SEED,
        "steps": REGRESSION_STEPS,
        "terrain": cfg.terrain.name,
        "command": list(cfg.command.fixed) if cfg.task == "command" else None,
        "metrics": {k: m[k] for k in REGRESSION_KEYS},
        "in_speed_loop": loop is not None,
        # the episode is bit-reproducible on this kind of processor only (lorm.utils.cpu_model)
        "cpu": cpu_model(),
    }


def refresh_regression(path: Path | str) -> dict:
    """Recompute and store the regression record of an existing policy file (its other metadata
    is kept); for policies exported before records existed."""
    from lorm.policies import load_policy, resolve_policy_path
    from lorm.utils import atomic_write_text

    path = resolve_policy_path(path)
    policy = load_policy(path)
    meta = dict(policy.meta, regression=regression_record(policy))
    atomic_write_text(path.with_suffix(".json"), json.dumps(meta, indent=1, default=str))
    return meta["regression"]


def _robot_checksum(cfg: LormConfig) -> str:
    from lorm.robot.model import robot_checksum

    return robot_checksum(cfg.servo, cfg.timestep)
