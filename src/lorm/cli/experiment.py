"""``lorm experiment list | run | table | report``: the paper's experiments, one command each
(:mod:`lorm.experiments`)."""

from __future__ import annotations

import sys
from pathlib import Path

from lorm.cli.common import CONTROL_STEPS, SEED, STEPS, CliError, integer, out_dir
from lorm.cli.train import train_config_from_args
from lorm.experiments.runner import EVAL_STEPS


def _seed_list(seeds) -> str:
    """Seeds for a reader (three or more consecutive ones as a range: 10-19)."""
    seeds = list(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}-{seeds[-1]}"
    return " ".join(map(str, seeds))


def run(args) -> None:
    from lorm.experiments import EXPERIMENTS, run_experiment

    if args.action == "list":
        if args.name is not None:
            raise CliError(f"lorm experiment list takes no NAME; got {args.name!r}")
        from lorm.experiments.registry import DEFAULT_SEEDS

        for name, exp in EXPERIMENTS.items():
            runs = len(exp.variants) * len(DEFAULT_SEEDS)  # what a plain `run NAME` trains
            seeds = f" Evaluation seeds {_seed_list(exp.eval_seeds)}." if exp.eval_seeds else ""
            print(f"{name:26s} {exp.paper:28s} {runs} runs x {exp.total_steps / 1e6:g}M steps: "
                  f"{exp.question}{seeds}")  # fmt: skip
        return
    if args.action == "report":
        from lorm.experiments.report import results_files, write_report

        if args.dry_run:
            raise CliError("--dry-run is for lorm experiment run")
        files = results_files(args.out, args.results or (), args.shipped, args.merge_shipped)
        path = write_report(files, args.page or Path(args.out) / "REPRODUCTION.md")
        print(f"wrote {path}")
        return
    if args.shipped or args.merge_shipped or args.page is not None or args.results:
        raise CliError("--results, --shipped, --merge-shipped and --page are for experiment report")
    if args.name is None:
        raise CliError(
            f"experiment {args.action} needs a NAME; valid: all, {', '.join(EXPERIMENTS)}"
        )
    if args.address is not None and args.backend != "ray":
        raise CliError("--address is the Ray cluster's address; it needs --backend ray")
    from lorm.experiments.plan import ALL, check_names

    check_names([args.name])  # one line naming the bad NAME and the valid choices, exit 2
    if args.dry_run and args.action != "run":
        raise CliError("--dry-run is for lorm experiment run")
    if args.name == ALL and args.action != "run":
        raise CliError(f"experiment {args.action} takes one experiment; {ALL} is for run")
    out_dir("--out", args.out)
    for flag, seeds in (("--seeds", args.seeds), ("--eval-seeds", args.eval_seeds or ())):
        if len(set(seeds)) != len(seeds):
            raise CliError(f"{flag}: each seed once; got {' '.join(map(str, seeds))}")
    train_over = {}
    if args.num_envs is not None:
        train_over["num_envs"] = args.num_envs
        train_config_from_args(args, "fast", {})  # --num-envs checked by the training config
    if args.action == "run" and (args.name == ALL or args.dry_run):
        from lorm.experiments.plan import run_grid

        done = run_grid(
            [args.name], Path(args.out), seeds=args.seeds, dry_run=args.dry_run,
            log=lambda line: print(line, file=sys.stderr), total_steps=args.total_steps,
            eval_seeds=args.eval_seeds, eval_steps=args.eval_steps, train_overrides=train_over,
            quiet=args.quiet, backend=args.backend, address=args.address,
        )  # fmt: skip
        for results in done.values():
            print(results["markdown"])
        if done:
            print(f"results written to {args.out}; the page: lorm experiment report --out "
                  f"{args.out}", file=sys.stderr)  # fmt: skip
        return
    results = run_experiment(
        args.name, Path(args.out), seeds=args.seeds, total_steps=args.total_steps,
        eval_seeds=args.eval_seeds, eval_steps=args.eval_steps, train_overrides=train_over,
        train_only_missing=args.action == "table", quiet=args.quiet,
        log=lambda line: print(line, file=sys.stderr), backend=args.backend,
        address=args.address,
    )  # fmt: skip
    print(results["markdown"])
    print(f"results written to {Path(args.out) / args.name}", file=sys.stderr)


def register(sub) -> None:
    """Add ``lorm experiment`` to the subcommands ``sub``."""
    from lorm.experiments.registry import DEFAULT_SEEDS, MIN_SEEDS
    from lorm.experiments.runner import BACKENDS, EVAL_SEEDS
    from lorm.training.presets import TrainConfig

    train_defaults = TrainConfig()
    p = sub.add_parser(
        "experiment",
        help="reproduce a table or figure of the paper: train, evaluate, tabulate (resumable)",
    )
    p.add_argument("action", choices=("list", "run", "table", "report"),
                   help="list the experiments; run (or resume) one, or all of them; table: "
                   "tabulate finished runs; report: the verdict on every claim of the paper, from "
                   "your results (OUT/*/results.json)")  # fmt: skip
    p.add_argument("name", nargs="?", help="experiment name (see `lorm experiment list`), or all: "
                   "every experiment, its runs and their time on this machine stated first")  # fmt: skip
    p.add_argument("--out", default="runs/experiments", help="output folder (default %(default)s)")
    p.add_argument(
        "--seeds", type=SEED, nargs="+", default=list(DEFAULT_SEEDS),
        help=f"training seeds (default {' '.join(map(str, DEFAULT_SEEDS))}: a verdict needs "
        f"{MIN_SEEDS})",
    )  # fmt: skip
    p.add_argument(
        "--total-steps", type=integer(1), help="env steps per run (default: the experiment's)"
    )
    p.add_argument(
        "--eval-seeds", type=SEED, nargs="+",
        help="evaluation seeds (default: the experiment's own, else "
        f"{' '.join(map(str, EVAL_SEEDS))}; lorm experiment list shows them)",
    )  # fmt: skip
    p.add_argument(
        "--eval-steps", type=STEPS, default=EVAL_STEPS,
        help=f"{CONTROL_STEPS} per evaluation episode (default %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--num-envs", type=int,
        help=f"simulations per training run (default {train_defaults.num_envs})",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--dry-run", action="store_true",
        help="run: print the plan only (runs to train, resume or reuse, and their time on this "
        "machine, from a probe of a few seconds per ground), train nothing",
    )  # fmt: skip
    p.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help="local: the runs one after the other here (default); ray: each (variant, seed) run "
        "as a task on a Ray cluster (pip install 'lorm[cluster]')",
    )  # fmt: skip
    p.add_argument(
        "--address", help="the Ray cluster to use, HOST:PORT or auto (default: RAY_ADDRESS, else "
        "the cluster last started on this machine, else a new Ray instance here)",
    )  # fmt: skip
    p.add_argument(
        "--results", nargs="+", type=Path, metavar="FILE",
        help="report: the results files to read (default OUT/*/results.json, your own)",
    )  # fmt: skip
    p.add_argument(
        "--merge-shipped", action="store_true",
        help="report: add the repository's measured results (docs/experiments/*.json); yours "
        "win for the same experiment",
    )  # fmt: skip
    p.add_argument(
        "--shipped", action="store_true",
        help="report: the repository's measured results alone (maintainers: lorm experiment "
        "report --shipped --page docs/REPRODUCTION.md regenerates the shipped page)",
    )  # fmt: skip
    p.add_argument(
        "--page", type=Path,
        help="report: the page to write (default OUT/REPRODUCTION.md)",
    )  # fmt: skip
    p.set_defaults(func=run)
