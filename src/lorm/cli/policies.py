"""``lorm policies``: the shipped policies, what each does and where it comes from."""

from __future__ import annotations

import json
import re
from pathlib import Path

from lorm.cli.common import CliError, print_json

# The exports of examples/rebuild-policies.sh that shipped policies were fine-tuned from (its
# header lists them; tests/test_output.py checks this table against it): paths that exist only
# where the script ran, shown to a user by the stage that makes them.
REBUILD_STAGES = {
    "runs/walk-base/selected-wc.zip": "stage 1 of examples/rebuild-policies.sh walk",
    "runs/walk/selected-wc.zip": "stage 2 of examples/rebuild-policies.sh walk",
    "runs/push-walk/selected-wc.zip": "stage 3 of examples/rebuild-policies.sh walk",
}
_PATH = re.compile(r"(?<!\S)\S*/(\S+)\.zip\b")  # another build machine's policy file


def readable(text: str) -> str:
    """A shipped policy's description with the build machine's paths replaced: a stage of
    examples/rebuild-policies.sh by its stage, any other path by the file's name."""
    for path, stage in REBUILD_STAGES.items():
        text = text.replace(path, stage)
    return _PATH.sub(lambda m: f"its build's {Path(m.group(0)).parent.name}/{m.group(1)}", text)


def run(args) -> None:
    from lorm.policies import shipped_policies

    if args.refresh_regression:
        from lorm.export import refresh_regression
        from lorm.policies import resolve_policy_path

        for name in args.refresh_regression:  # every name checked before any episode runs
            try:
                resolve_policy_path(name)
            except (FileNotFoundError, ValueError) as exc:
                raise CliError(f"--refresh-regression: {exc}") from None
        for name in args.refresh_regression:
            rec = refresh_regression(name)
            print(f"{name}: regression episode seed {rec['seed']}, {rec['steps']} steps on "
                  f"{rec['terrain']}: {rec['metrics']}")  # fmt: skip
        return
    shipped = shipped_policies()
    rows = {}
    for name, path in shipped.items():
        meta = json.loads(path.with_suffix(".json").read_text())
        rows[name] = {
            "path": str(path),
            "task": meta["env_config"]["task"],
            "steps": meta["train"].get("steps"),
            "description": readable(meta.get("description", "")),
            "provenance": meta.get("provenance"),
            "selection": meta.get("selection"),
            "speed_loop": meta.get("speed_loop"),  # the loop its network runs in (lorm.speed_loop)
        }
    if args.json:
        print_json(rows)
        return
    if not shipped:
        print("no policies are shipped with this installation")
    for name, row in rows.items():
        loop = row["speed_loop"]
        in_loop = f"; runs in its speed loop {json.dumps(loop)}" if loop else ""
        print(
            f"{name:16s} task={row['task']:8s} steps={row['steps']}  {row['description']}{in_loop}"
        )


def register(sub) -> None:
    """Add ``lorm policies`` to the subcommands ``sub``."""
    p = sub.add_parser("policies", help="list shipped policies")
    p.add_argument("--json", action="store_true", help="with provenance and selection")
    p.add_argument(
        "--refresh-regression", nargs="+", metavar="POLICY",
        help="maintainers: re-record the regression episode of these policies (after a change "
        "that alters trajectories on purpose; default: none)",
    )  # fmt: skip
    p.set_defaults(func=run)
