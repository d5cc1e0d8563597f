"""``lorm robot``: run a lorm controller on a Darwin-OP, check its bus, simulate one.

| command | what |
|---|---|
| ``lorm robot run POLICY --port P`` | the controller on the robot every 32 ms, with the safety stops (:mod:`lorm.hardware.loop`) and a log (:mod:`lorm.hardware.runlog`) |
| ``lorm robot check --port P [--json]`` | power the servos (torque stays off), ping the 21 devices, print IDs, models, positions, voltages, temperatures, return delays and the missing ones |
| ``lorm robot sim`` | a simulated Darwin-OP on a pseudo-terminal (:mod:`lorm.hardware.sim`); prints its device path first |
| ``lorm robot plot LOG --out PNG`` | a run's log drawn |

Every input of ``run`` is checked before anything is sent on the bus: a bad option, log path,
schedule file or policy (one with another observation than the robot's), a missing port or one
that is not a serial port; then a ping of the CM-730 tells a Dynamixel bus at the right baud rate
from anything else. Each is one line on stderr and exit code 2. A run ends with one line saying
why: exit code 0 for a planned end (``--seconds``, Ctrl-C, SIGTERM), 1 for a fault stop.
``check`` exits 1 when a device is missing.

``register(subparsers)`` adds ``robot`` to ``lorm``'s parser; ``python -m lorm.hardware.cli robot
...`` runs it alone.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from lorm.hardware import constants as hw


class UsageError(ValueError):
    """A bad input: one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, f"lorm: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _positive(name: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{name} must be a number > 0; got {text!r}")
        return value

    return parse


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1; got {text!r}")
    return value


def _tilt(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= 90:
        raise argparse.ArgumentTypeError(f"must be in (0, 90] degrees; got {text!r}")
    return value


def _voltage(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 16:
        raise argparse.ArgumentTypeError(f"must be in [0, 16] V; got {text!r}")
    return value


# --- the parser ------------------------------------------------------------------------------------
def _add_port(p: argparse.ArgumentParser) -> None:
    from lorm.hardware.bus import REPLY_TIMEOUT_S

    p.add_argument("--port", required=True, help="the CM-730's serial port (e.g. /dev/ttyUSB0, "
                   "or the /dev/pts/N that lorm robot sim prints)")  # fmt: skip
    p.add_argument(
        "--baud",
        type=int,
        default=hw.BAUD_RATE,
        help=f"baud rate (default {hw.BAUD_RATE}, the Darwin-OP's)",
    )
    p.add_argument(
        "--reply-timeout-ms",
        type=_positive("--reply-timeout-ms"),
        metavar="MS",
        help="how long a step's read waits for each device's reply (default "
        f"{REPLY_TIMEOUT_S * 1e3:g} ms); a silent device costs this twice per step",
    )


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``robot`` (``run``, ``check``, ``sim``, ``plot``) to ``lorm``'s sub-commands."""
    from lorm.hardware.sim import add_arguments as sim_arguments

    robot = subparsers.add_parser(
        "robot", help="run a policy on a Darwin-OP over its Dynamixel bus, check the bus, or "
        "simulate a robot on a pseudo-terminal", description="Run a lorm controller on a Darwin-OP over its Dynamixel bus, check the bus, "
        "or simulate a Darwin-OP on a pseudo-terminal (docs/HARDWARE.md).",
    )  # fmt: skip
    sub = robot.add_subparsers(dest="robot_command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run POLICY on the robot (32 ms steps, safety stops, log)")
    run.add_argument(
        "policy",
        metavar="POLICY",
        help="a shipped name, a policy .zip or an .onnx export (robot observation)",
    )
    _add_port(run)
    cmd = run.add_mutually_exclusive_group()
    cmd.add_argument(
        "--command",
        nargs=3,
        type=float,
        metavar=("VX", "VY", "WZ"),
        help="the command: v_x, v_y [m/s], ω_z [rad/s] (default 0 0 0)",
    )
    cmd.add_argument(
        "--command-schedule",
        metavar="FILE",
        help="rows t v_x v_y ω_z (s, m/s, m/s, rad/s), as lorm eval takes them (default: none)",
    )
    cmd.add_argument("--keyboard", action="store_true",
                     help="steer from the terminal: w/s v_x ±0.05, a/d v_y ±0.025, q/e ω_z ±0.1, "
                     "space: stand")  # fmt: skip
    run.add_argument(
        "--seconds",
        type=_positive("--seconds"),
        metavar="S",
        help="end the run (with the safe stop) after S seconds of walking (default: run until a stop)",
    )
    run.add_argument("--log", metavar="FILE.jsonl", help="the run's log (default "
                     "robot-run-<UTC time>.jsonl)")  # fmt: skip
    run.add_argument(
        "--tilt-limit",
        type=_tilt,
        default=40.0,
        metavar="DEG",
        help="stop when the torso tilts past DEG from upright (default 40)",
    )
    run.add_argument(
        "--min-voltage",
        type=_voltage,
        default=10.5,
        metavar="V",
        help="stop when the battery stays below V for 0.5 s (default 10.5)",
    )
    run.add_argument(
        "--overrun-steps",
        type=_count,
        default=5,
        metavar="N",
        help="stop when N steps in a row finish past the next step's deadline (default 5)",
    )
    stop = run.add_mutually_exclusive_group()
    stop.add_argument(
        "--torque-off-at-stop",
        dest="torque_off",
        action="store_true",
        default=True,
        help="after the safe pose, torque off (default)",
    )
    stop.add_argument(
        "--hold-at-stop",
        dest="torque_off",
        action="store_false",
        help="after the safe pose, keep holding it",
    )
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="power the servos, ping all 21 devices and list them")
    _add_port(check)
    check.add_argument("--json", action="store_true", help="one JSON object")
    check.set_defaults(func=cmd_check)

    sim = sub.add_parser("sim", help="a simulated Darwin-OP on a pseudo-terminal (prints its path)")
    sim_arguments(sim)
    sim.set_defaults(func=cmd_sim)

    plot = sub.add_parser("plot", help="draw a run's log as a PNG")
    plot.add_argument("log", metavar="LOG", help="a run's log (lorm robot run --log)")
    plot.add_argument("--out", required=True, metavar="PNG", help="the picture to write (.png)")
    plot.set_defaults(func=cmd_plot)
    return robot


# --- policies ----------------------------------------------------------------------------------------
def _policy_metadata(policy: str) -> dict | None:
    """The JSON beside a policy .zip or shipped name (None where there is none: a run or
    checkpoint folder); FileNotFoundError for no such policy."""
    from lorm.policies import resolve_policy_path

    meta = resolve_policy_path(policy).with_suffix(".json")
    return json.loads(meta.read_text()) if meta.is_file() else None


def load_controller(policy: str):
    """The controller of ``policy``, refused (UsageError) unless it observes what a robot
    measures (``observation == "robot"``)."""
    from lorm.export_onnx import controller_for

    def refuse(observation) -> None:
        if observation != "robot":
            raise UsageError(
                f"POLICY {policy} observes {observation!r}, quantities a robot does not measure; "
                "lorm robot run needs a policy with the robot observation (observation 'robot')"
            )

    try:
        if not str(policy).endswith(".onnx"):  # its metadata first: loading a .zip needs torch
            meta = _policy_metadata(policy)
            if meta is not None:
                refuse(meta.get("env_config", {}).get("observation", "paper"))
        ctrl = controller_for(policy)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        if isinstance(exc, UsageError):
            raise
        raise UsageError(f"POLICY {policy}: {exc}") from None
    refuse(getattr(ctrl, "observation", "paper"))
    return ctrl


def policy_p_gain(controller) -> int:
    """The MX-28 P gain matching the position gain of the policy's servo model (HARDWARE H4)."""
    from lorm.robot.servo import get_servo_model

    kp = getattr(controller, "kp", None)
    if kp is None:
        meta = getattr(controller, "meta", {}) or {}
        env = meta.get("env_config", {})
        kp = get_servo_model(env.get("servo", "webots")).kp
    return hw.p_gain_for_kp(float(kp))


# --- commands ----------------------------------------------------------------------------------------
def _command_source(args, ranges=None):
    """The run's command: ``--command-schedule``, ``--keyboard`` (within ``ranges``, see
    :class:`_Keyboard`) or ``--command``."""
    from lorm.hardware.loop import constant_command, schedule_command

    if args.command_schedule is not None:
        return schedule_command(_read_schedule(args.command_schedule))
    if args.keyboard:
        if not sys.stdin.isatty():
            raise UsageError("--keyboard needs a terminal on stdin")
        return _Keyboard(ranges)
    command = args.command if args.command is not None else (0.0, 0.0, 0.0)
    if not all(math.isfinite(v) for v in command):
        raise UsageError(f"--command {command}: three finite numbers VX VY WZ")
    return constant_command(command)


def _read_schedule(path: str):
    """Rows t v_x v_y ω_z of a schedule file, the format of ``lorm eval --command-schedule``."""
    try:
        from lorm.cli.options import read_command_schedule
    except ImportError:  # the lorm command line is not installed with this package
        read_command_schedule = None
    if read_command_schedule is None:
        raise UsageError("--command-schedule needs lorm's command line (lorm.cli)")
    try:
        return read_command_schedule(path)
    except Exception as exc:  # its CliError: one line
        raise UsageError(str(exc)) from None


COMMAND_RANGE_KEYS = ("vx_range", "vy_range", "wz_range")  # env_config.command: v_x, v_y, ω_z


def command_ranges(controller) -> np.ndarray:
    """(3, 2) low, high of v_x, v_y [m/s] and ω_z [rad/s]: the command ranges the policy was
    trained with (its metadata's ``env_config.command``); UsageError where the metadata lacks
    them."""
    meta = getattr(controller, "meta", {}) or {}
    command = (meta.get("env_config") or {}).get("command") or {}
    try:
        ranges = np.array([command[k] for k in COMMAND_RANGE_KEYS], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        ranges = None
    if ranges is None or ranges.shape != (3, 2) or not np.all(ranges[:, 0] <= ranges[:, 1]):
        raise UsageError(f"--keyboard: the policy's metadata has no command ranges "
                         f"(env_config.command {', '.join(COMMAND_RANGE_KEYS)})")  # fmt: skip
    return ranges


class _Keyboard:
    """The command from single keys on the terminal (see ``--keyboard``), read by a thread; each
    axis stays within ``ranges`` ((3, 2) low, high: :func:`command_ranges`, the ranges the policy
    was trained with; None: unbounded). Each key prints the command, clamped, on stderr."""

    STEPS = {"w": (0, 0.05), "s": (0, -0.05), "a": (1, 0.025), "d": (1, -0.025),
             "q": (2, 0.1), "e": (2, -0.1)}  # fmt: skip
    AXES = ("v_x", "v_y", "ω_z")

    def __init__(self, ranges=None):
        import threading

        self.command = np.zeros(3)
        self.ranges = (np.array([[-np.inf, np.inf]] * 3) if ranges is None
                       else np.asarray(ranges, dtype=np.float64))  # fmt: skip
        threading.Thread(target=self._read, daemon=True).start()

    def press(self, key: str) -> int | None:
        """Apply one key; the axis (0 v_x, 1 v_y, 2 ω_z) it would have taken past its range."""
        if key == " ":
            self.command[:] = 0.0
        elif key in self.STEPS:
            axis, step = self.STEPS[key]
            low, high = self.ranges[axis]
            wanted = round(self.command[axis] + step, 4)
            self.command[axis] = min(max(wanted, low), high)
            if self.command[axis] != wanted:
                return axis
        return None

    def _read(self):
        import termios
        import tty

        fd = sys.stdin.fileno()
        old = termios.tcgetattr(fd)
        try:
            tty.setcbreak(fd)
            while True:
                key = sys.stdin.read(1)
                if not key:  # the terminal closed
                    return
                axis = self.press(key)
                note = "" if axis is None else f" ({self.AXES[axis]} at its trained limit)"
                print(f"\rcommand {self.command[0]:+.2f} {self.command[1]:+.3f} "
                      f"{self.command[2]:+.2f}{note:<28}", end="", file=sys.stderr,
                      flush=True)  # fmt: skip
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)

    def __call__(self, t: float) -> np.ndarray:
        return self.command.copy()


def _log_path(args) -> Path:
    import datetime

    if args.log is None:
        stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
        return Path(f"robot-run-{stamp}.jsonl")
    path = Path(args.log)
    if not path.parent.is_dir():
        raise UsageError(f"--log {args.log}: folder {path.parent} does not exist")
    if path.is_dir():
        raise UsageError(f"--log {args.log} is a folder; give a file name")
    return path


def open_port(port: str, baud: int, reply_timeout_ms: float | None = None):
    """The bus on ``port``, opened but nothing sent yet; UsageError (exit 2) for a missing port,
    one that is not a serial port, a baud rate the SDK lacks, a slow USB latency timer."""
    from lorm.hardware.bus import (
        MAX_LATENCY_TIMER_MS,
        REPLY_TIMEOUT_S,
        Bus,
        BusError,
        latency_timer_ms,
    )

    timeout = REPLY_TIMEOUT_S if reply_timeout_ms is None else reply_timeout_ms / 1e3
    bus = Bus(port, baud, reply_timeout_s=timeout)
    try:
        bus.open()
    except BusError as exc:
        raise UsageError(str(exc)) from None
    latency = latency_timer_ms(port)
    if latency is not None and latency > MAX_LATENCY_TIMER_MS:
        bus.close()
        raise UsageError(
            f"--port {port}: the USB adapter's latency timer is {latency} ms, each read would "
            f"wait that long; set it to 1: echo 1 | sudo tee /sys/bus/usb-serial/devices/"
            f"{Path(port).name}/latency_timer"
        )
    return bus


def find_cm730(bus) -> None:
    """Ping the CM-730: UsageError (exit 2, port closed) unless a Darwin-OP's bus answers."""
    from lorm.hardware.bus import BusError

    try:
        bus.find_cm730()
    except BusError as exc:
        bus.close()
        raise UsageError(str(exc)) from None


def open_bus(port: str, baud: int, reply_timeout_ms: float | None = None):
    """:func:`open_port`, then :func:`find_cm730`."""
    bus = open_port(port, baud, reply_timeout_ms)
    find_cm730(bus)
    return bus


def run_robot(controller, bus, commands, options, log_path, header: dict):
    """One run (the runtime with its log); returns the :class:`lorm.hardware.loop.Stop`."""
    from lorm.hardware.loop import Runtime
    from lorm.hardware.runlog import RunLog

    start_pose = np.asarray(controller.start_pose(commands(0.0)), dtype=np.float64)
    log = RunLog(log_path, {**header, "p_gain": options.p_gain,
                            "options": {k: v for k, v in vars(options).items()},
                            "start_pose": start_pose.round(6).tolist()})  # fmt: skip
    return Runtime(bus, controller, commands, options, log).run()


def finish(stop, log_path) -> None:
    """The run's one line; exit code 1 for a fault stop."""
    print(f"lorm robot run: {'FAULT ' if stop.fault else ''}stop: {stop.message} "
          f"(step {stop.step}; log {log_path})", file=sys.stderr)  # fmt: skip
    if stop.fault:
        raise SystemExit(stop.exit_code)


def cmd_run(args) -> None:
    from lorm.hardware.loop import RunOptions

    log_path = _log_path(args)
    if args.keyboard and not sys.stdin.isatty():
        raise UsageError("--keyboard needs a terminal on stdin")
    commands = _command_source(args) if not args.keyboard else None
    bus = open_port(args.port, args.baud, args.reply_timeout_ms)  # sends nothing
    try:
        controller = load_controller(args.policy)
        ranges = command_ranges(controller) if args.keyboard else None
    except UsageError:
        bus.close()
        raise
    options = RunOptions(seconds=args.seconds, tilt_limit_deg=args.tilt_limit,
                         min_voltage=args.min_voltage, torque_off_at_stop=args.torque_off,
                         overrun_steps=args.overrun_steps,
                         p_gain=policy_p_gain(controller))  # fmt: skip
    find_cm730(bus)
    if args.keyboard:
        commands = _command_source(args, ranges)  # within the trained command ranges
    try:
        stop = run_robot(controller, bus, commands, options, log_path,
                         {"policy": args.policy, "port": args.port})  # fmt: skip
    finally:
        bus.close()
    if args.keyboard:  # the keyboard's command line ends with a carriage return, not a newline
        print(file=sys.stderr)
    finish(stop, log_path)


def check_bus(bus) -> dict:
    """Power the servos (torque stays off) and read every device: the ``check --json`` object."""
    from lorm.hardware.bus import BusError
    from lorm.hardware.imu import torso_from_board
    from lorm.sensors import raw_to_accel, raw_to_gyro, ticks_to_angle

    bus.power_on()
    devices, missing = [], []
    for dxl_id in hw.DEVICE_IDS:
        entry = {"id": dxl_id, "name": hw.joint_of(dxl_id)}
        model, error = bus.ping(dxl_id)
        entry["present"] = model is not None
        if model is None:
            missing.append(dxl_id)
            devices.append(entry)
            continue
        entry["model"] = model
        entry["model_ok"] = model == (hw.CM730_MODEL_NUMBER if dxl_id == hw.CM730_ID
                                      else hw.MX28_MODEL_NUMBER)  # fmt: skip
        try:
            entry["return_delay_us"] = bus.read(dxl_id, hw.ADDR_RETURN_DELAY, 1)[0] * 2
            if dxl_id == hw.CM730_ID:
                d = bus.read(dxl_id, hw.CM730_READ_START, hw.CM730_READ_LENGTH)
                word = [d[i] | (d[i + 1] << 8) for i in range(0, 12, 2)]
                gyro = torso_from_board("gyro", [word[2], word[1], word[0]])
                accel = torso_from_board("accel", word[3:6])
                entry.update(voltage=d[12] * hw.VOLTAGE_UNIT,
                             gyro_rad_s=np.round(raw_to_gyro(gyro), 3).tolist(),
                             accel_m_s2=np.round(raw_to_accel(accel), 2).tolist())  # fmt: skip
            else:
                d = bus.read(dxl_id, hw.MX28_PRESENT_POSITION, 8)
                ticks = d[0] | (d[1] << 8)
                p_gain = bus.read(dxl_id, hw.MX28_P_GAIN, 1)[0]
                torque = bus.read(dxl_id, hw.MX28_TORQUE_ENABLE, 1)[0]
                entry.update(position=ticks, angle_deg=round(math.degrees(ticks_to_angle(ticks)),
                                                             2),
                             voltage=d[6] * hw.VOLTAGE_UNIT, temperature_c=d[7], p_gain=p_gain,
                             torque_enable=torque)  # fmt: skip
        except BusError as exc:
            entry["error"] = str(exc)
        devices.append(entry)
    return {"port": bus.port_name, "baud": bus.baud, "found": len(devices) - len(missing),
            "total": len(devices), "missing": missing,
            "missing_names": [hw.device_name(i) for i in missing], "devices": devices}  # fmt: skip


def _check_text(result: dict) -> str:
    lines = [f"{result['port']} at {result['baud']} baud: {result['found']} of {result['total']} "
             "devices answer" + (f"; missing: {', '.join(result['missing_names'])}"
                                 if result["missing"] else "")]  # fmt: skip
    lines.append(f"{'ID':>3}  {'device':<10} {'model':>6} {'ticks':>5} {'angle':>8} {'volt':>5} "
                 f"{'temp':>5} {'P':>3} {'delay':>6}")  # fmt: skip
    for d in result["devices"]:
        if not d["present"]:
            lines.append(f"{d['id']:>3}  {d['name']:<10} MISSING (no reply to ping)")
            continue

        def f(key, fmt, unit="", d=d):
            return format(d[key], fmt) + unit if key in d else "-"

        lines.append(f"{d['id']:>3}  {d['name']:<10} {d['model']:>6} {f('position', '>5')} "
                     f"{f('angle_deg', '>7.1f', '°')} {f('voltage', '>4.1f', 'V')} "
                     f"{f('temperature_c', '>4d', 'C')} {f('p_gain', '>3d')} "
                     f"{f('return_delay_us', '>4d', 'µs')}"
                     + (f"  error: {d['error']}" if "error" in d else ""))  # fmt: skip
    cm = next((d for d in result["devices"] if d["id"] == hw.CM730_ID and d["present"]), None)
    if cm is not None and "accel_m_s2" in cm:
        lines.append(f"IMU (torso axes): gyro {cm['gyro_rad_s']} rad/s, accel {cm['accel_m_s2']} "
                     "m/s² (standing still: about [0, 0, 9.8])")  # fmt: skip
    return "\n".join(lines)


def cmd_check(args) -> None:
    bus = open_bus(args.port, args.baud, args.reply_timeout_ms)
    try:
        result = check_bus(bus)
    finally:
        bus.close()
    print(json.dumps(result) if args.json else _check_text(result), flush=True)
    if result["missing"]:
        raise SystemExit(1)


def cmd_sim(args) -> None:
    from lorm.hardware.sim import SimulatedRobot, options_from_args, serve

    options = options_from_args(args)  # ValueError: one line, exit 2
    serve(SimulatedRobot(options))


def cmd_plot(args) -> None:
    from lorm.hardware.runlog import plot_log, read_log

    out = Path(args.out)
    if out.suffix != ".png":
        raise UsageError(f"--out {args.out}: a .png file")
    print(f"wrote {plot_log(read_log(args.log), out)}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """``python -m lorm.hardware.cli robot ...``: the ``robot`` command alone."""
    parser = _Parser(prog="lorm")
    register(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2
    try:
        args.func(args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    except (ValueError, OSError) as exc:
        print(f"lorm: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lorm: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
