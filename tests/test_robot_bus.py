"""`lorm robot` against the simulated Darwin-OP on a pseudo-terminal (lorm.hardware.sim): every
fault path of issue 44's table. The runtime runs the code a robot would run (dynamixel-sdk on the
pty); the controllers are the test ones of tests/robot_helpers.py, which need no trained policy.

Steps, not milliseconds, are what these tests count: the test machine may be loaded, so the reply
timeout is widened (robot_helpers.REPLY_TIMEOUT_MS), overruns do not stop the runs here, and
where the robot's motion matters (a walk, a fall) the simulation runs in lockstep (32 ms of
physics per goal write)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tty
from dataclasses import dataclass

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk")

from robot_helpers import (  # noqa: E402
    PYTHON,
    REPLY_TIMEOUT_MS,
    ROOT,
    TEST_OPTIONS,
    HoldController,
    ReferenceController,
    Sim,
)  # fmt: skip

from lorm.hardware import constants as hw  # noqa: E402
from lorm.hardware.bus import Bus  # noqa: E402
from lorm.hardware.cli import main, run_robot  # noqa: E402
from lorm.hardware.loop import RunOptions, constant_command, safe_pose  # noqa: E402
from lorm.hardware.runlog import read_log  # noqa: E402
from lorm.robot.constants import JOINT_INDEX, JOINT_RANGES  # noqa: E402
from lorm.sensors import angle_to_ticks  # noqa: E402


@dataclass
class _Result:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capfd):
    """``lorm robot ARGS`` in this process (``python -m lorm.hardware.cli robot ARGS``)."""

    def run(*args) -> _Result:
        capfd.readouterr()
        code = main(["robot", *args])
        out, err = capfd.readouterr()
        return _Result(code, out, err)

    return run


def _run(tmp_path, sim, controller, **options):
    """The runtime in this process on ``sim``'s port; returns (stop, log)."""
    bus = Bus(sim.port, reply_timeout_s=REPLY_TIMEOUT_MS / 1e3)
    bus.open()
    bus.find_cm730()
    log_path = tmp_path / "run.jsonl"
    opts = RunOptions(**{**TEST_OPTIONS, **options})
    try:
        stop = run_robot(controller, bus, constant_command([0.0, 0.0, 0.0]), opts, log_path,
                         {"policy": type(controller).__name__, "port": sim.port})  # fmt: skip
    finally:
        bus.close()
    return stop, read_log(log_path)


def _torques(state) -> list[int]:
    return [state["servos"][str(i)]["torque_enable"] for i in hw.SERVO_IDS]


def _goals(state) -> np.ndarray:
    return np.array([state["servos"][str(i)]["goal_position"] for i in hw.SERVO_IDS])


# --- lorm robot check ------------------------------------------------------------------------------
def test_check_lists_20_of_21_devices_and_names_the_missing_one(tmp_path, cli):
    with Sim(tmp_path, "--missing", "5") as sim:
        out = cli("check", "--port", sim.port, "--json", "--reply-timeout-ms", "500")
        text = cli("check", "--port", sim.port, "--reply-timeout-ms", "500")
        sim.stop()
    assert out.returncode == 1, out.stderr
    result = json.loads(out.stdout)
    assert (result["found"], result["total"], result["missing"]) == (20, 21, [5])
    assert result["missing_names"] == ["servo 5 (ArmLowerR)"]
    cm730 = next(d for d in result["devices"] if d["id"] == 200)
    assert cm730["model"] == hw.CM730_MODEL_NUMBER and cm730["voltage"] == 12.0
    assert cm730["accel_m_s2"][2] > 9.0  # held upright: +1 g along the torso's z
    servo = next(d for d in result["devices"] if d["id"] == 13)
    assert servo["model"] == 29 and servo["temperature_c"] == 35 and servo["torque_enable"] == 0
    assert text.returncode == 1
    assert "20 of 21 devices answer; missing: servo 5 (ArmLowerR)" in text.stdout.splitlines()[0]


# --- bad inputs: one line, exit 2, nothing sent ------------------------------------------------------
def test_bad_inputs_are_one_line_exit_2_and_nothing_sent(tmp_path, cli):
    master, slave = os.openpty()  # a serial port where nothing answers
    tty.setraw(slave)
    quiet = os.ttyname(slave)
    with Sim(tmp_path) as sim:
        runs = {
            "paper observation": cli("run", "fast-plain", "--port", sim.port),
            "no such policy": cli("run", "no-such-policy", "--port", sim.port),
            "tilt limit": cli("run", "walk", "--port", sim.port, "--tilt-limit", "120"),
            "schedule": cli("run", "walk", "--port", sim.port, "--command-schedule", "/no/file"),
            "log folder": cli("run", "walk", "--port", sim.port, "--log", "/no/dir/x.jsonl"),
            "unknown baud": cli("check", "--port", sim.port, "--baud", "12345"),
        }
        untouched = sim.stop()
    with Sim(tmp_path) as sim:
        wrong_baud = cli("check", "--port", sim.port, "--baud", "57600")
        at_57600 = sim.stop()
    runs.update({
        "no such port": cli("run", "walk", "--port", "/dev/no-such-port"),
        "not a serial port": cli("check", "--port", str(ROOT / "README.md")),
        "not a dynamixel bus": cli("check", "--port", quiet, "--reply-timeout-ms", "5"),
        "wrong baud": wrong_baud,
    })  # fmt: skip
    os.close(master)
    os.close(slave)
    for what, r in runs.items():
        assert r.returncode == 2, (what, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("lorm: error:"), (
            what, r.stderr)  # fmt: skip
        assert r.stdout == "", what
    assert "observes 'paper'" in runs["paper observation"].stderr
    assert "--tilt-limit" in runs["tilt limit"].stderr
    assert "no such device" in runs["no such port"].stderr
    assert "no CM-730 (ID 200)" in runs["not a dynamixel bus"].stderr
    assert "57600" in runs["wrong baud"].stderr and "1000000" in runs["wrong baud"].stderr
    # Nothing reached the simulated bus from the refused runs; at the wrong baud rate only the
    # ping went out, not understood, and no write: the servos stay unpowered.
    assert untouched["bytes_received"] == 0 and untouched["packets"] == {}
    assert at_57600["bytes_received"] > 0 and at_57600["packets"] == {}
    assert at_57600["cm730"]["power"] == 0


# --- a planned run: start move, clamped targets, P gain, --seconds, the log ---------------------------
class _OutOfRange(HoldController):
    """Holds the start pose but asks the head tilt for 2 rad, past its range (-0.36, 0.94)."""

    def step_raw(self, *readings):
        targets = super().step_raw(*readings)
        targets[JOINT_INDEX["Head"]] = 2.0
        return targets


def test_a_planned_run_moves_clamps_writes_p_gain_and_logs(tmp_path):
    ctrl = _OutOfRange()
    with Sim(tmp_path) as sim:
        stop, log = _run(tmp_path, sim, ctrl, seconds=1.0, torque_off_at_stop=False)
        state = sim.stop()
    assert (stop.code, stop.fault, stop.exit_code) == ("seconds", False, 0)
    modes = [s["mode"] for s in log["steps"]]
    n_start = round(TEST_OPTIONS["start_move_s"] / 0.032)
    assert modes[:n_start] == ["start"] * n_start and modes[-1] == "stop" and "run" in modes
    assert ctrl.resets == [0] and ctrl.steps == modes.count("run")
    head = JOINT_INDEX["Head"]
    run_targets = np.array([s["targets"] for s in log["steps"] if s["mode"] == "run"])
    assert np.all(run_targets[:, head] == JOINT_RANGES["Head"][1])
    # The start move ends in the controller's start pose; the stop holds the safe pose.
    last_start = next(s for s in reversed(log["steps"]) if s["mode"] == "start")
    assert np.allclose(last_start["targets"], ctrl.pose, atol=1e-6)
    assert list(_goals(state)) == list(angle_to_ticks(safe_pose(ctrl.pose)))
    assert _torques(state) == [1] * 20  # --hold-at-stop
    assert {s["p_gain"] for s in state["servos"].values()} == {251}
    assert state["cm730"]["power"] == 1
    assert log["stop"]["code"] == "seconds" and log["header"]["p_gain"] == 251
    step = log["steps"][n_start + 2]
    for key in (
        "t",
        "wall",
        "work_s",
        "bus_s",
        "ticks",
        "gyro",
        "accel",
        "voltage",
        "tilt_deg",
        "command",
        "observation",
        "action",
        "targets",
        "goal_ticks",
        "counters",
    ):
        assert step[key] is not None, key
    assert len(step["observation"]) == 20 + 3 + 3 + 3 and step["voltage"] == 12.0
    png = tmp_path / "run.png"
    assert main(["robot", "plot", str(tmp_path / "run.jsonl"), "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_the_bench_refuses_bad_options_in_one_line(capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    import robot_loop

    for argv, says in ((["--seconds", "0"], "--seconds must be > 0; got 0.0"),
                       (["--policy", "fast-plain"], "observes 'paper'")):  # fmt: skip
        with pytest.raises(SystemExit) as exc:
            robot_loop.main(argv)
        err = capsys.readouterr().err.strip().splitlines()
        assert exc.value.code == 2 and says in err[-1], err


# --- faults ------------------------------------------------------------------------------------------
def test_a_servo_silent_from_step_100_stops_within_3_steps_naming_it(tmp_path):
    log_path = tmp_path / "silent.jsonl"
    # Silent after 101 bulk reads (the pose at start, then steps 0-99): from step 100, on a
    # machine of any speed.
    with Sim(tmp_path, "--silent-servo", "11", "--after-reads", "101") as sim:
        r = subprocess.run([PYTHON, str(ROOT / "tests" / "robot_helpers.py"), sim.port,
                            str(log_path), "hold", "0"], capture_output=True, text=True,
                           cwd=ROOT, timeout=120)  # fmt: skip
        state = sim.stop()
    assert r.returncode == 1, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "servo 11 (LegUpperR) stopped answering" in line and "FAULT" in line
    log = read_log(log_path)
    first_missing = next(s["step"] for s in log["steps"] if 11 in s["missing"])
    retries = log["steps"][first_missing - 1]["counters"]["retries"]
    assert first_missing == 100 - retries  # each retry is a bulk read of the hundred
    assert log["stop"]["code"] == "servo_silent" and log["stop"]["step"] - first_missing <= 2
    # The safe stop, then torque off on every servo that still listens.
    assert log["steps"][-1]["mode"] == "stop"
    torques = _torques(state)
    assert torques[10] == 1 and torques[:10] + torques[11:] == [0] * 19


def test_corrupt_packets_are_retried_counted_and_the_run_goes_on(tmp_path):
    # The robot stands (this test is about packets): an open-loop gait in real time tilted past
    # the 40° limit within 2 s on some runs, its motion depending on the machine's timing.
    with Sim(tmp_path, "--corrupt", "0.01", "--seed", "3") as sim:
        stop, log = _run(tmp_path, sim, HoldController(), seconds=2.0)
        state = sim.stop()
    assert stop.code == "seconds", stop.message
    counters = log["stop"]["counters"]
    assert state["packets"]["corrupted replies"] >= 3
    assert counters["corrupt"] + counters["timeouts"] >= 3 and counters["retries"] >= 3
    assert counters["bulk_reads"] > len(log["steps"])  # the retries are extra bulk reads
    assert log["steps"][-1]["counters"]["corrupt"] == counters["corrupt"]


def test_ctrl_c_mid_walk_goes_to_the_safe_pose_then_torque_off(tmp_path):
    log_path = tmp_path / "sigint.jsonl"
    with Sim(tmp_path, "--lockstep") as sim:  # the open-loop gait steps at any machine speed
        proc = subprocess.Popen([PYTHON, str(ROOT / "tests" / "robot_helpers.py"), sim.port,
                                 str(log_path), "reference", "0"], stderr=subprocess.PIPE,
                                text=True, cwd=ROOT)  # fmt: skip
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:  # until it has walked ten steps (of its gait's 18)
            if log_path.exists() and log_path.read_text().count('"mode":"run"') >= 10:
                break
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        state = sim.stop()
    assert proc.returncode == 0, err
    assert "stopped by Ctrl-C (SIGINT)" in err.strip().splitlines()[-1]
    log = read_log(log_path)
    assert log["stop"]["code"] == "interrupted" and not log["stop"]["fault"]
    stops = [s for s in log["steps"] if s["mode"] == "stop"]
    pose = angle_to_ticks(safe_pose(ReferenceController().pose))
    assert len(stops) == round(TEST_OPTIONS["stop_move_s"] / 0.032)
    assert stops[-1]["goal_ticks"] == list(pose)
    assert list(_goals(state)) == list(pose) and _torques(state) == [0] * 20


def test_tilt_past_the_limit_stops_within_2_steps_with_torque_off(tmp_path):
    # Lockstep: 32 ms of physics per step, so that "2 control steps" is the robot's time.
    with Sim(tmp_path, "--lockstep", "--push-at", "0.8", "--push-force", "15") as sim:
        stop, log = _run(tmp_path, sim, HoldController(), seconds=6.0)
        state = sim.stop()
    assert stop.code == "tilt" and stop.fault, stop.message
    assert state["fall_wall"] is not None  # the simulated torso did tilt past 40°
    fallen = next(s["step"] for s in log["steps"] if s["wall"] >= state["fall_wall"])
    assert stop.step - fallen <= 2
    assert _torques(state) == [0] * 20


def test_a_servo_missing_at_start_moves_nothing(tmp_path):
    with Sim(tmp_path, "--missing", "3") as sim:
        stop, log = _run(tmp_path, sim, HoldController(), seconds=1.0)
        state = sim.stop()
    assert stop.code == "bus" and stop.fault and "servo 3 (ArmUpperR)" in stop.message
    assert _torques(state) == [0] * 20 and state["physics_steps"] == 0
    assert "SYNC WRITE" not in state["packets"]


def test_low_voltage_stops(tmp_path):
    with Sim(tmp_path, "--low-voltage-at", "0.3", "--low-voltage", "9.6") as sim:
        stop, log = _run(tmp_path, sim, HoldController(), seconds=5.0)
        state = sim.stop()
    assert stop.code == "low_voltage" and stop.fault
    assert stop.message == "battery at 9.6 V, below --min-voltage 10.5 V"
    low = [s for s in log["steps"] if s["voltage"] < 10.5]
    assert stop.step - low[0]["step"] >= round(0.5 / 0.032) - 1  # held for 0.5 s, not one dip
    assert _torques(state) == [0] * 20


class _Slow(HoldController):
    def step_raw(self, *readings):
        time.sleep(0.05)  # longer than the 32 ms period
        return super().step_raw(*readings)


def test_overruns_in_a_row_stop_the_run(tmp_path):
    with Sim(tmp_path) as sim:
        stop, log = _run(tmp_path, sim, _Slow(), seconds=5.0, overrun_steps=4)
        sim.stop()
    assert stop.code == "overrun" and stop.fault
    assert "overran its 32 ms period 4 steps in a row" in stop.message
    run = [s for s in log["steps"] if s["mode"] == "run"]
    assert all(s["overrun"] for s in run[-4:])


# --- the walk of the first row ------------------------------------------------------------
def _robot_walk() -> bool:
    meta = json.loads((ROOT / "src" / "lorm" / "data" / "policies" / "walk.json").read_text())
    return meta["env_config"].get("observation", "paper") == "robot"


@pytest.mark.slow
@pytest.mark.skipif(
    not _robot_walk(),
    reason="the shipped walk does not observe what a robot "
    "measures (env_config.observation != 'robot'): it cannot run on the bus",
)
def test_walk_through_the_simulated_bus_matches_lorm_eval(tmp_path):
    sys.path.insert(0, str(ROOT / "bench"))
    from robot_loop import measure  # bench/robot_loop.py

    result = measure(policy="walk", command=(0.3, 0.0, 0.0), seconds=30.0, seed=0,
                     reply_timeout_ms=REPLY_TIMEOUT_MS, lockstep=True)  # fmt: skip
    assert result["stop"] == "seconds" and not result["fell"]
    assert abs(result["speed_bus"] - result["speed_eval"]) <= 0.1 * abs(result["speed_eval"])
