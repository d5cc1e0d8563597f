"""``lorm train``: PPO training into a run folder, from the defaults, a TOML/YAML config file
(:mod:`lorm.cli.config_file`) and the flags, in that order; ``--resume`` continues a run with its
saved settings."""

from __future__ import annotations

import sys
from pathlib import Path

from lorm.cli.common import CliError, one_line, option_name, out_dir
from lorm.cli.config_file import read_config_file
from lorm.cli.options import env_config_from_args, env_options


def train_env_defaults():
    """lorm train's env config before --config and the flags: the defaults with
    TRAINING_DEFAULTS (the paper's action noise sigma = 0.01), as every experiment's run."""
    from lorm.envs.config import config_from_dict
    from lorm.experiments.registry import TRAINING_DEFAULTS

    return config_from_dict(dict(TRAINING_DEFAULTS))


def run(args) -> None:
    from lorm.training import train

    env_cfg, cfg = train_configs(args)
    if args.init_from is not None and not args.resume:  # checked before any work, by its flag
        from lorm.training.train import initial_policy

        try:
            initial_policy(env_cfg, cfg, where=f"--init-from {args.init_from!r}")
        except ValueError as exc:
            raise CliError(one_line(exc)) from None
    out = train(
        env_cfg, cfg, Path(args.out), resume=args.resume, quiet=args.quiet, command=sys.argv,
        clean=args.overwrite,
    )  # fmt: skip
    print(summary_line(out))


def _duration(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min" if hours else f"{minutes} min {secs:02d} s"


def summary_line(policy: Path) -> str:
    """``lorm train``'s last line, on stdout with or without a terminal: where the policy is,
    and from the run's learning curve (progress.csv, :mod:`lorm.run_folder`) its samples, the
    training wall-clock, and the final forward speed [m/s] and episode reward (means over the
    last 100 episodes, ``-`` before the first episode ended)."""
    import math

    from lorm.run_folder import read_progress

    rows = read_progress(policy.parent)
    if not rows:
        return f"policy written to {policy}"
    last = rows[-1]

    def shown(key: str, fmt: str) -> str:
        value = last[key]
        return "-" if math.isnan(value) else format(value, fmt)

    return (f"policy written to {policy}: {int(last['steps']):,} samples in "
            f"{_duration(last['wall_s'])} of training; final forward speed "
            f"{shown('forward_speed_mps', '.3f')} m/s, episode reward {shown('ep_rew_mean', '.1f')}"
            )  # fmt: skip


def train_configs(args):
    """The env and training configs ``lorm train`` runs with for these parsed arguments: the
    defaults, then the config file (or, with --resume, the run's saved settings), then the flags.
    Checks everything and raises CliError before any work."""
    from lorm.envs.config import config_from_dict
    from lorm.experiments.registry import TRAINING_DEFAULTS
    from lorm.training import TrainConfig, get_preset

    if not args.out:
        raise CliError("--out must name a run folder; got an empty name")
    out_dir("--out", args.out)
    if args.resume and args.overwrite:
        raise CliError("--resume continues the run in --out, --overwrite deletes it: give one")
    file_cfg = read_config_file(args.config) if args.config else {}
    where = f"config file {args.config}" if args.config else "the run's saved settings"
    saved = saved_run(Path(args.out)) if args.resume else None
    try:
        if saved is not None:  # --resume: the run's own settings; flags may only agree with them
            env_base = config_from_dict(saved["env"])
            if file_cfg.get("env"):
                env_base = config_from_dict({**saved["env"], **file_cfg["env"]})
            train_over = {k: v for k, v in saved["train"].items() if k != "preset"}
            train_over.update(file_cfg.get("train") or {})
            preset_default = saved["train"].get("preset", TrainConfig.preset)
        else:
            # Training defaults to the paper's action noise (sigma = 0.01); file and flags override.
            env_base = config_from_dict({**TRAINING_DEFAULTS, **(file_cfg.get("env") or {})})
            train_over = dict(file_cfg.get("train", {}))
            preset_default = TrainConfig.preset
    except ValueError as exc:
        raise CliError(f"{where}: env: {one_line(exc)}") from None
    env_cfg = env_config_from_args(args, env_base)
    if isinstance(train_over.get("net_arch"), list):
        train_over["net_arch"] = tuple(train_over["net_arch"])
    preset = args.preset or train_over.pop("preset", preset_default)
    train_over.pop("preset", None)
    try:
        get_preset(preset, **train_over)
    except ValueError as exc:
        raise CliError(f"{where}: train: {one_line(exc)}") from None
    return env_cfg, train_config_from_args(args, preset, train_over)


_TRAIN_FLAGS = ("total_steps", "seed", "num_envs", "nthread", "checkpoint_every", "init_from")


def train_config_from_args(args, preset: str, overrides: dict):
    """The training config of ``preset`` with ``overrides`` and the training flags; each error
    names its flag."""
    from lorm.training import get_preset

    overrides = dict(overrides)
    for arg in _TRAIN_FLAGS:
        value = getattr(args, arg, None)
        if value is None:
            continue
        try:
            get_preset(preset, **{**overrides, arg: value})
        except ValueError as exc:
            raise CliError(f"{option_name(arg)}: {one_line(exc)}") from None
        overrides[arg] = value
    return get_preset(preset, **overrides)


def saved_run(run: Path) -> dict | None:
    from lorm.run_folder import CorruptRunConfig, is_run, read_run_config

    if not is_run(run):
        return None  # train() reports the missing checkpoint
    try:
        return read_run_config(run)
    except CorruptRunConfig as exc:
        raise CliError(
            f"--resume: the run's {exc.path} is corrupt: {one_line(exc.reason)}"
        ) from None


def register(sub) -> None:
    """Add ``lorm train`` to the subcommands ``sub``."""
    from lorm.training.presets import PRESETS, TrainConfig
    from lorm.training.train import FIRST_CHECKPOINT

    train_defaults = TrainConfig()
    train_env = train_env_defaults()  # what the env flags of lorm train change
    p = sub.add_parser("train", help="train a LORM policy with PPO")
    env_options(p, train_env)
    p.add_argument(
        "--preset", choices=tuple(PRESETS),
        help="fast: ours for 2 cores; paper: Table 1; tuned: the second Optuna study of "
        f"docs/guide/training.md; tuned-v1: its first (default {TrainConfig.preset})",
    )  # fmt: skip
    p.add_argument(
        "--config",
        help="YAML or TOML file with 'env' and 'train' sections (e.g. examples/walk.toml), "
        "optionally 'base = OTHER' (a file it is merged over, table by table); its values replace "
        "the defaults shown here, and flags replace its values (default: none)",
    )  # fmt: skip
    p.add_argument(
        "--total-steps", type=int, help=f"env steps (default {train_defaults.total_steps})"
    )
    p.add_argument("--seed", type=int, help=f"random seed >= 0 (default {train_defaults.seed})")
    p.add_argument(
        "--num-envs", type=int, help=f"simulations per batch (default {train_defaults.num_envs})"
    )
    p.add_argument("--nthread", type=int, help=f"MuJoCo threads (default {train_defaults.nthread})")
    p.add_argument(
        "--checkpoint-every", type=int,
        help=f"env steps between checkpoints (default {train_defaults.checkpoint_every}; the "
        f"first comes at min({FIRST_CHECKPOINT}, this), each after the PPO update that reaches "
        "it); Ctrl-C or SIGTERM also writes one, after the update in progress",
    )  # fmt: skip
    p.add_argument(
        "--init-from", metavar="POLICY",
        help="start from this policy's networks and observation normalisation instead of fresh "
        "ones (fine-tuning): a shipped name, .zip, run folder or checkpoint trained for the same "
        "task and networks (default: fresh)",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument(
        "--resume", action="store_true",
        help="continue the run in --out with its saved settings (only a longer --total-steps "
        "may be given)",
    )  # fmt: skip
    p.add_argument(
        "--overwrite", action="store_true", help="delete an earlier run's files in --out first"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
