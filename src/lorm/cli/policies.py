"""``lorm policies``: the shipped policies, what each does and where it comes from."""

from __future__ import annotations

import json

from lorm.cli.common import print_json


def run(args) -> None:
    from lorm.policies import shipped_policies

    if args.refresh_regression:
        from lorm.export import refresh_regression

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
            "description": meta.get("description", ""),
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
