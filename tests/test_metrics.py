"""Metrics contract and rollout file format on hand-built rollouts (numbers worked out in comments)."""

from __future__ import annotations

import io
import json
import math
import zipfile

import numpy as np
import pytest

from lorm.evaluation import METRIC_KEYS, Rollout, aggregate, compute_metrics, format_table
from lorm.evaluation.metrics import forward_speed
from lorm.evaluation.rollout import ARRAY_FIELDS
from lorm.robot.constants import CONTROL_DT, NUM_JOINTS

STEPS = 1440  # the paper's evaluation length (RESULTS, "Walking on plains")


def make_rollout(
    xy: np.ndarray,
    yaw: np.ndarray | float = 0.0,
    steps: int | None = None,
    dt: float = CONTROL_DT,
    **kwargs,
) -> Rollout:
    """A rollout whose torso follows world (x, y) rows ``xy`` at height 0.3 m with yaw ``yaw``."""
    xy = np.asarray(xy, dtype=np.float64)
    n = xy.shape[0]
    steps = n - 1 if steps is None else steps
    pos = np.column_stack([xy, np.full(n, 0.3)])
    euler = np.zeros((n, 3))
    euler[:, 2] = yaw
    vel = np.gradient(pos, dt, axis=0) if n > 1 else np.zeros((n, 3))
    nq = 7 + NUM_JOINTS
    qpos = np.zeros((n, nq))
    qpos[:, :3] = pos
    fields = dict(
        base_pos=pos,
        euler=euler,
        base_lin_vel=vel,
        base_ang_vel=np.zeros((n, 3)),
        joint_pos=np.zeros((n, NUM_JOINTS)),
        qpos=qpos,
        push_force=np.zeros((n, 3)),
        control_dt=dt,
        terrain="plain",
        seed=0,
        target_speed_mps=None,
        fall_step=None,
        steps=steps,
        policy="test",
    )
    fields.update(kwargs)
    return Rollout(**fields)


def line(speed: float, steps: int = STEPS, direction_rad: float = 0.0, start=(0.0, 0.0)):
    """World (x, y) of a straight walk at ``speed`` m/s along ``direction_rad``."""
    t = np.arange(steps + 1) * CONTROL_DT
    d = speed * t
    return np.column_stack(
        [start[0] + d * math.cos(direction_rad), start[1] + d * math.sin(direction_rad)]
    )


def test_straight_line_at_0p1():
    # 1440 steps * 0.032 s = 46.08 s; 0.1 m/s * 46.08 s = 4.608 m; 4.608 / 1440 = 0.0032 m/step.
    m = compute_metrics(make_rollout(line(0.1)))
    assert tuple(m) == METRIC_KEYS
    assert m["steps"] == 1440
    assert m["duration_s"] == pytest.approx(46.08)
    assert m["forward_distance_m"] == pytest.approx(4.608)
    assert m["mean_speed_mps"] == pytest.approx(0.1)
    assert m["distance_per_step_m"] == pytest.approx(0.0032)
    assert m["abs_lateral_deviation_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["max_lateral_deviation_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["relative_deviation"] == pytest.approx(0.0, abs=1e-12)
    assert m["max_heading_deviation_deg"] == pytest.approx(0.0)
    assert m["fell"] is False and m["fall_step"] is None
    assert m["target_speed_mps"] is None and m["tracking_accuracy"] is None
    assert m["terrain"] == "plain" and m["seed"] == 0
    json.dumps(m, allow_nan=False)  # plain, finite JSON


def test_rotated_start_walking_along_plus_y():
    # Start yaw 90 deg at world (1, 2), walking along world +y: in the start frame that is straight
    # ahead, so forward = 0.1 * 46.08 = 4.608 m (positive) and lateral = 0.
    r = make_rollout(line(0.1, direction_rad=math.pi / 2, start=(1.0, 2.0)), yaw=math.pi / 2)
    m = compute_metrics(r)
    assert m["forward_distance_m"] == pytest.approx(4.608)
    assert m["mean_speed_mps"] == pytest.approx(0.1)
    assert m["abs_lateral_deviation_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["max_heading_deviation_deg"] == pytest.approx(0.0)


def test_walking_sideways_relative_to_start_heading_is_lateral():
    # Start yaw 90 deg but walking along world +x: that is the start frame's -y (to the right).
    # forward = 0, |lateral| = 4.608 m, relative deviation undefined -> None.
    m = compute_metrics(make_rollout(line(0.1), yaw=math.pi / 2))
    assert m["forward_distance_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["abs_lateral_deviation_m"] == pytest.approx(4.608)
    assert m["relative_deviation"] is None


def test_lateral_drift_and_paper_numbers():
    # y drifts at 0.01 m/s: end |y| = 0.01 * 46.08 = 0.4608 m, relative = 0.4608 / 4.608 = 0.1.
    xy = line(0.1)
    xy[:, 1] = 0.01 * np.arange(STEPS + 1) * CONTROL_DT
    m = compute_metrics(make_rollout(xy))
    assert m["abs_lateral_deviation_m"] == pytest.approx(0.4608)
    assert m["max_lateral_deviation_m"] == pytest.approx(0.4608)
    assert m["relative_deviation"] == pytest.approx(0.1)
    # Paper Fig. 13: 22.48 m in 1440 steps -> 22.48 / 46.08 = 0.4878 m/s (reported 0.488), end
    # deviation 0.31 m -> 0.31 / 22.48 = 1.38 % (reported 1.4 %). Path wanders out to 0.5 m.
    s = np.linspace(0.0, 1.0, STEPS + 1)
    xy = np.column_stack([22.48 * s, 0.31 * s + 0.5 * np.sin(np.pi * s) ** 2])
    m = compute_metrics(make_rollout(xy))
    assert m["mean_speed_mps"] == pytest.approx(0.48785, abs=1e-5)
    assert m["relative_deviation"] == pytest.approx(0.01379, abs=1e-5)
    assert m["max_lateral_deviation_m"] > 0.5


def test_heading_deviation_wraps():
    # Yaw from 179 deg through 180 to -179 deg (= 181): the deviation is 2 deg, not 358.
    yaw = np.radians(np.linspace(179.0, 181.0, 11))
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    m = compute_metrics(make_rollout(line(0.1, steps=10), yaw=yaw))
    assert m["max_heading_deviation_deg"] == pytest.approx(2.0)
    # A 16.2 deg swing to one side and back (paper Fig. 13B max): max is 16.2.
    yaw = np.radians(16.2) * np.sin(np.linspace(0, np.pi, 101))
    assert compute_metrics(make_rollout(line(0.1, steps=100), yaw=yaw))[
        "max_heading_deviation_deg"
    ] == pytest.approx(16.2)


def test_fall():
    # Fell at step 100 after walking at 0.2 m/s: duration 100 * 0.032 = 3.2 s, distance 0.64 m.
    m = compute_metrics(make_rollout(line(0.2, steps=100), fall_step=100))
    assert m["fell"] is True and m["fall_step"] == 100
    assert m["duration_s"] == pytest.approx(3.2)
    assert m["forward_distance_m"] == pytest.approx(0.64)
    assert m["mean_speed_mps"] == pytest.approx(0.2)


def test_tracking_accuracy():
    # Exact tracking of 0.1 m/s -> 1.0; 0.1 m/s against a 0.125 target -> 1 - 0.025/0.125 = 0.8.
    assert compute_metrics(make_rollout(line(0.1), target_speed_mps=0.1))[
        "tracking_accuracy"
    ] == pytest.approx(1.0)
    m = compute_metrics(make_rollout(line(0.1), target_speed_mps=0.125))
    assert m["target_speed_mps"] == 0.125
    assert m["tracking_accuracy"] == pytest.approx(0.8)
    # Paper uphill: 0.295 m/s for a 0.313 target -> 1 - 0.018/0.313 = 0.9425 (reported 94.0 %).
    m = compute_metrics(make_rollout(line(0.295), target_speed_mps=0.313))
    assert m["tracking_accuracy"] == pytest.approx(0.9425, abs=1e-4)


def test_backward_and_zero_steps_are_null_safe():
    m = compute_metrics(make_rollout(line(-0.1, steps=50)))
    assert m["forward_distance_m"] < 0 and m["relative_deviation"] is None
    m = compute_metrics(make_rollout(np.zeros((1, 2)), target_speed_mps=0.1))
    assert m["steps"] == 0 and m["mean_speed_mps"] is None and m["tracking_accuracy"] is None
    json.dumps(m, allow_nan=False)


def test_forward_speed_window():
    # Constant 0.1 m/s: every one-cycle (18-step) average is 0.1; first sample at 18 * 0.032 s.
    t, v = forward_speed(make_rollout(line(0.1, steps=100)), window_steps=18)
    assert len(t) == 100 - 18 + 1 and t[0] == pytest.approx(18 * CONTROL_DT)
    np.testing.assert_allclose(v, 0.1)


def test_aggregate_and_table():
    m1 = compute_metrics(make_rollout(line(0.1), seed=1))
    m2 = compute_metrics(make_rollout(line(0.3, steps=100), seed=2, fall_step=100))
    agg = aggregate([m1, m2])
    # speeds 0.1, 0.3 -> mean 0.2, population std 0.1; fall rate 1/2; fall_step only from m2.
    assert agg["num_rollouts"] == 2 and agg["seeds"] == [1, 2]
    assert agg["mean_speed_mps"]["mean"] == pytest.approx(0.2)
    assert agg["mean_speed_mps"]["std"] == pytest.approx(0.1)
    assert agg["mean_speed_mps"]["min"] == pytest.approx(0.1)
    assert agg["mean_speed_mps"]["max"] == pytest.approx(0.3)
    assert agg["fell"]["mean"] == pytest.approx(0.5)
    assert agg["fall_step"] == {"mean": 100.0, "std": 0.0, "min": 100.0, "max": 100.0, "n": 1}
    assert agg["tracking_accuracy"]["n"] == 0 and agg["tracking_accuracy"]["mean"] is None
    assert "terrain" not in agg and "seed" not in agg
    json.dumps(agg, allow_nan=False)
    with pytest.raises(ValueError):
        aggregate([])

    table = format_table({"reference": m1, "fast-plain": m2})
    assert "reference" in table and "fast-plain" in table
    assert "3.00x" in table and "1.00x" in table  # 0.3 / 0.1
    assert "yes@100" in table
    for row in ("mean speed", "forward distance", "lateral dev", "heading", "fell"):
        assert row in table


def test_save_load_round_trip(tmp_path):
    r = make_rollout(line(0.1, steps=20), target_speed_mps=0.313, fall_step=20, seed=7)
    r.push_force[5:8] = [10.0, 0.0, 0.0]
    path = r.save(tmp_path / "sub" / "ep.npz")
    assert path.exists() and not list(path.parent.glob(".*"))  # no temp file left behind
    back = Rollout.load(path)
    for name in ARRAY_FIELDS:
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    assert (back.control_dt, back.terrain, back.seed, back.target_speed_mps) == (
        r.control_dt,
        "plain",
        7,
        0.313,
    )
    assert (back.fall_step, back.steps, back.policy) == (20, 20, "test")
    assert compute_metrics(back) == compute_metrics(r)
    # None scalars survive too.
    none = make_rollout(line(0.1, steps=3), seed=None)
    back = Rollout.load(none.save(tmp_path / "none.npz"))
    assert back.seed is None and back.target_speed_mps is None and back.fall_step is None


def test_load_corrupt_or_mismatched(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="garbage.npz"):
        Rollout.load(garbage)
    good = make_rollout(line(0.1, steps=5)).save(tmp_path / "good.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError):
        Rollout.load(truncated)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match="format_version"):
        Rollout.load(other)
    # A file whose arrays disagree with `steps` is rejected by validation.
    with zipfile.ZipFile(good) as z, zipfile.ZipFile(tmp_path / "bad.npz", "w") as out:
        for item in z.namelist():
            data = z.read(item)
            if item == "steps.npy":
                buf = io.BytesIO()
                np.save(buf, np.asarray(9))
                data = buf.getvalue()
            out.writestr(item, data)
    with pytest.raises(ValueError, match="shape"):
        Rollout.load(tmp_path / "bad.npz")
    with pytest.raises(FileNotFoundError):
        Rollout.load(tmp_path / "missing.npz")


def test_constructor_validates_shapes():
    with pytest.raises(ValueError, match="joint_pos"):
        make_rollout(line(0.1, steps=5), joint_pos=np.zeros((6, 12)))
    with pytest.raises(ValueError, match="steps"):
        make_rollout(line(0.1, steps=5), steps=10)
    with pytest.raises(ValueError, match="fall_step"):
        make_rollout(line(0.1, steps=5), fall_step=6)
