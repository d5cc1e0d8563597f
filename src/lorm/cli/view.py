"""``lorm view``: a policy walking live in the browser (MuJoCo Studio's web viewer), or a recorded
rollout replayed."""

from __future__ import annotations

import sys

from lorm.cli.common import SEED, CliError
from lorm.cli.options import (
    add_command_args,
    add_speed_loop_args,
    add_terrain_args,
    policy_eval_config,
    speed_loop_arg,
    terrain_from_args,
)


def _check_listen(host: str, port: int) -> None:
    """Refuse a --host or --port the viewer could not listen on, before anything is loaded."""
    import socket

    if not 0 <= port <= 65535:
        raise CliError(f"--port {port}: must be 0 (the first free port from 8080) or 1-65535")
    try:  # port 0: only the host is checked (the viewer scans for a free port itself)
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise CliError(f"--host {host!r}: not an address of this machine ({exc})") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError as exc:
            where = f"--port {port} --host {host}" if port else f"--host {host}"
            raise CliError(f"{where}: cannot listen there: {exc.strerror}") from None


def run(args) -> None:
    """``lorm view``: a policy walking live (or a rollout replayed) in the browser."""
    if (args.policy is None) == (args.rollout is None):
        raise CliError("lorm view needs a POLICY or --rollout FILE.npz (one of them)")
    if args.rollout is not None:
        for flag, given in (("--reference", args.reference), ("--command", args.command),
                            ("--speed-loop", args.speed_loop)):  # fmt: skip
            if given:
                raise CliError(f"{flag} needs a POLICY; a rollout is a recorded episode")
    _check_listen(args.host, args.port)
    terrain = (
        terrain_from_args(args) if args.terrain is not None else None
    )  # a bad terrain fails here
    from lorm.viz.viewer import LiveViewer, PolicyScene, RolloutScene

    if args.rollout is not None:
        from lorm.evaluation.rollout import Rollout

        rollout = Rollout.load(args.rollout)
        scene = RolloutScene(rollout, terrain)
        what = f"rollout {args.rollout} ({rollout.policy}, {rollout.steps} steps)"
    else:
        from lorm.policies import load_policy

        policy = load_policy(args.policy)
        env_cfg = policy_eval_config(args, policy)
        scene = PolicyScene(policy, env_cfg, seed=args.seed, reference=args.reference,
                            speed_loop=speed_loop_arg(args, policy))  # fmt: skip
        what = f"policy {policy.name} on {env_cfg.terrain.name}"
        if scene.commanded:
            what += f", command {' '.join(f'{v:g}' for v in scene.command)}"
        if scene.loop is not None:
            what += ", in the speed loop"
    viewer = LiveViewer(scene, host=args.host, port=args.port, light=args.light)
    url = viewer.start()
    keys = "arrows: v_x / ω_z, A/D: v_y, space: stop, " if scene.commanded else ""
    import signal

    # Ctrl-C is ours, not the viewer's, from before the URL is printed: a Ctrl-C right after the
    # line once reached the viewer's handler, and the exit crashed in its server threads
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        print(f"lorm view: {what} at {url} ({keys}R: restart; Ctrl-C to quit)", flush=True)
        viewer.wait()
    except KeyboardInterrupt:
        import os

        print("lorm view: stopped", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(0)  # Studio's server threads need not end at once; nothing is left to write


def register(sub) -> None:
    """Add ``lorm view`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "view",
        help="watch a policy walk live in the browser (MuJoCo Studio's web viewer), or replay a "
        "rollout",
    )  # fmt: skip
    p.add_argument(
        "policy", nargs="?",
        help="policy file, run folder, checkpoint, .onnx or shipped name (see `lorm policies`)",
    )  # fmt: skip
    p.add_argument("--rollout", metavar="FILE.npz", help="replay a recorded episode instead "
                   "(lorm eval --save-rollout FILE.npz; default: the policy walks live)")  # fmt: skip
    add_terrain_args(p, default=None, given="default the policy's or the rollout's")
    add_command_args(p, live=True)
    p.add_argument(
        "--reference", action="store_true",
        help="the open-loop reference gait walks beside the policy (translucent robot)",
    )  # fmt: skip
    add_speed_loop_args(p)
    p.add_argument(
        "--seed", type=SEED, default=0, help="episode seed, as lorm eval's (default %(default)s)"
    )
    p.add_argument(
        "--port", type=int, default=0,
        help="HTTP port (default %(default)s: the first free one from 8080)",
    )  # fmt: skip
    p.add_argument(
        "--host", default="127.0.0.1",
        help="interface to listen on (default %(default)s; 0.0.0.0 for other machines: the "
        "viewer has no authentication)",
    )  # fmt: skip
    p.add_argument(
        "--light", action="store_true",
        help="no shadows, reflections or post-processing (for browsers without a GPU)",
    )  # fmt: skip
    p.set_defaults(func=run)
