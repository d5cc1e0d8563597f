"""The log of a ``lorm robot run``: one JSON object per line, written as the run goes (a run that
dies still leaves every step before), read back by :func:`read_log` and drawn by
``lorm robot plot LOG``.

| line ``type`` | fields |
|---|---|
| ``header`` | ``format`` (``lorm-robot-log``), ``version``, ``policy``, ``port``, ``options``, ``joint_names``, ``p_gain``, ``start_pose`` [rad], ``started`` (UTC, ISO 8601) |
| ``step`` | ``step``, ``mode`` (start, run, stop), ``t`` [s since the first step], ``wall`` [s, Unix time], ``period_s`` (since the last step's start), ``work_s`` (read to write), ``bus_s`` (the step's bulk reads), ``write_s``, ``overrun``, ``ticks`` (20 present positions), ``gyro_board``, ``accel_board`` (CM-730 counts, board X, Y, Z), ``gyro``, ``accel`` (counts in torso axes), ``voltage`` [V], ``tilt_deg``, ``missing`` (IDs), ``errors`` (ID -> error byte), ``bulk_reads``, ``command``, ``observation``, ``action`` (run steps, when the controller has them), ``targets`` [rad], ``goal_ticks``, ``counters`` (the bus's, cumulative: bulk reads, retries, timeouts, corrupt) |
| ``stop`` | ``code``, ``message``, ``fault``, ``step``, ``counters`` |
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path

import numpy as np

from lorm.hardware.imu import torso_from_board
from lorm.robot.constants import JOINT_NAMES

FORMAT = "lorm-robot-log"
VERSION = 1


def _list(x):
    return None if x is None else np.asarray(x).tolist()


class RunLog:
    """Writes a run's log to ``path`` (JSON lines)."""

    def __init__(self, path: Path | str, header: dict):
        self.path = Path(path)
        self.file = self.path.open("w", encoding="utf-8")
        head = {"type": "header", "format": FORMAT, "version": VERSION,
                "joint_names": list(JOINT_NAMES),
                "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                **header}  # fmt: skip
        self._write(head)
        self.file.flush()

    def _write(self, obj: dict) -> None:
        self.file.write(json.dumps(obj, separators=(",", ":")) + "\n")

    def step(self, *, read, controller, targets, goal_ticks, command, **fields) -> None:
        obs = getattr(controller, "last_observation", None) if controller is not None else None
        act = getattr(controller, "last_action", None) if controller is not None else None
        row = {"type": "step", **fields,
               "ticks": _list(read.ticks), "gyro_board": _list(read.gyro_board),
               "accel_board": _list(read.accel_board),
               "gyro": _list(torso_from_board("gyro", read.gyro_board)),
               "accel": _list(torso_from_board("accel", read.accel_board)),
               "voltage": round(float(read.voltage), 2), "missing": list(read.missing),
               "errors": {str(k): v for k, v in read.errors.items()},
               "bulk_reads": read.bulk_reads, "command": _list(command),
               "observation": _list(obs), "action": _list(act),
               "targets": _list(np.round(targets, 6)), "goal_ticks": _list(goal_ticks)}  # fmt: skip
        self._write(row)
        self.file.flush()  # a run that dies keeps every step before

    def stop(self, stop, counters: dict) -> None:
        self._write({"type": "stop", "code": stop.code, "message": stop.message,
                     "fault": stop.fault, "step": stop.step, "counters": counters})  # fmt: skip
        self.close()

    def close(self) -> None:
        if not self.file.closed:
            self.file.close()


def read_log(path: Path | str) -> dict:
    """A run log as ``{"header": {...}, "steps": [{...}, ...], "stop": {...} or None}``; raises
    ValueError for a file that is not a lorm robot log (a truncated last line is dropped)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"robot log {path} not found")
    header, steps, stop = None, [], None
    lines = path.read_text(encoding="utf-8").splitlines()
    for n, line in enumerate(lines, 1):
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            if n == len(lines):
                break  # the run died while writing its last line
            raise ValueError(f"{path} line {n} is not JSON: not a lorm robot log") from None
        kind = obj.get("type")
        if kind == "header":
            header = obj
        elif kind == "step":
            steps.append(obj)
        elif kind == "stop":
            stop = obj
    if header is None or header.get("format") != FORMAT:
        raise ValueError(f"{path} is not a lorm robot log (no {FORMAT} header)")
    return {"header": header, "steps": steps, "stop": stop}


def column(log: dict, name: str, mode: str | None = None) -> np.ndarray:
    """One field of every step (of ``mode`` only, if given) as an array (NaN for None)."""
    rows = [s.get(name) for s in log["steps"] if mode is None or s["mode"] == mode]
    return np.array([np.nan if v is None else v for v in rows], dtype=np.float64)


def plot_log(log: dict, out: Path | str) -> Path:
    """A PNG of the run: loop timing, tilt and voltage, leg targets against positions, command."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lorm.sensors import ticks_to_angle

    t = column(log, "t")
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(t, column(log, "period_s") * 1e3, label="period")
    ax[0].plot(t, column(log, "work_s") * 1e3, label="work (read to write)")
    ax[0].plot(t, column(log, "bus_s") * 1e3, label="bulk read")
    ax[0].set_ylabel("ms")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, column(log, "tilt_deg"), label="tilt [deg]")
    ax[1].plot(t, column(log, "voltage"), label="voltage [V]")
    ax[1].legend(loc="upper right")
    ticks = np.array([s["ticks"] for s in log["steps"]], dtype=np.float64)
    targets = np.array([s["targets"] for s in log["steps"]], dtype=np.float64)
    if len(ticks):
        q = ticks_to_angle(ticks)
        for name in ("LegUpperR", "LegLowerR", "AnkleR"):
            j = JOINT_NAMES.index(name)
            (line,) = ax[2].plot(t, targets[:, j], label=f"{name} target")
            ax[2].plot(t, q[:, j], "--", color=line.get_color(), label=f"{name} present")
    ax[2].set_ylabel("rad")
    ax[2].legend(loc="upper right", fontsize=7)
    cmd = np.array([s["command"] if s["command"] is not None else [np.nan] * 3
                    for s in log["steps"]], dtype=np.float64)  # fmt: skip
    if len(cmd):
        for k, label in enumerate(("v_x [m/s]", "v_y [m/s]", "ω_z [rad/s]")):
            ax[3].plot(t, cmd[:, k], label=label)
    ax[3].legend(loc="upper right")
    ax[3].set_xlabel("time [s]")
    stop = log["stop"]
    fig.suptitle(f"{log['header'].get('policy')}: " + (stop["message"] if stop else "no stop line"))
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
