"""Tests of the recorded reference motion (paper "General framework", "Symmetrization of reference")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lorm.reference.motion import (
    FORMAT_VERSION,
    PACKAGE_REFERENCE,
    ReferenceMotion,
    load_reference,
)
from lorm.robot.constants import HALF_PHASES, NUM_PHASES
from lorm.robot.model import robot_checksum
from lorm.robot.state import STATE_DIM
from lorm.symmetry import mirror_free_joint, mirror_joints, mirror_state
from lorm.utils import environment_versions

ARRAYS = ("states", "actions", "qpos", "qvel")


@pytest.fixture(scope="module")
def ref() -> ReferenceMotion:
    return load_reference(servo="webots", expected_checksum=robot_checksum("webots"))


def test_shipped_reference_loads(ref):
    assert ref.states.shape == (NUM_PHASES, STATE_DIM) == (18, 35)
    assert ref.actions.shape == (18, 20)
    assert ref.qpos.shape[0] == ref.qvel.shape[0] == 18
    for name in ARRAYS:
        assert np.all(np.isfinite(getattr(ref, name))), name
    assert ref.metadata["format_version"] == FORMAT_VERSION
    assert ref.metadata["robot_checksum"] == robot_checksum("webots")
    assert ref.metadata["symmetrized"] is False
    # Torso at x = y = 0 in every phase, and the gait actually moves the joints.
    np.testing.assert_array_equal(ref.qpos[:, :2], 0.0)
    assert np.ptp(ref.actions, axis=0).max() > 0.1


def test_symmetrized_phases_mirror_first_half(ref):
    sym = ref.symmetrized()
    h = HALF_PHASES
    jq, jv = np.array(ref.metadata["joint_qpos"]), np.array(ref.metadata["joint_qvel"])
    assert sym.metadata["symmetrized"] is True
    # Phases 0-8 are untouched.
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(sym, name)[:h], getattr(ref, name)[:h])
    for k in range(h):
        np.testing.assert_array_equal(sym.states[k + h], mirror_state(ref.states[k], "exact"))
        np.testing.assert_array_equal(sym.actions[k + h], mirror_joints(ref.actions[k]))
        p, v = mirror_free_joint(ref.qpos[k, :7], ref.qvel[k, :6])
        np.testing.assert_array_equal(sym.qpos[k + h, :7], p)
        np.testing.assert_array_equal(sym.qvel[k + h, :6], v)
        np.testing.assert_array_equal(sym.qpos[k + h, jq], mirror_joints(ref.qpos[k, jq]))
        np.testing.assert_array_equal(sym.qvel[k + h, jv], mirror_joints(ref.qvel[k, jv]))
    # Every qpos / qvel entry is either the free joint or a joint angle: nothing left unmirrored.
    assert sorted([*range(7), *jq]) == list(range(ref.qpos.shape[1]))
    assert sorted([*range(6), *jv]) == list(range(ref.qvel.shape[1]))
    # The joint angles of the state are the joint angles of qpos.
    np.testing.assert_array_equal(sym.states[:, 15:], sym.qpos[:, jq])
    # The original is not modified (frozen dataclass, copied arrays).
    assert ref.metadata["symmetrized"] is False


def test_symmetrized_is_close_to_recorded(ref):
    """The engine's gait is nearly symmetric already, so mirroring changes the joints little."""
    sym = ref.symmetrized()
    assert np.abs(sym.actions - ref.actions).max() < 0.2


def test_checksum_mismatch_is_refused():
    with pytest.raises(ValueError, match="lorm reference build"):
        load_reference(servo="webots", expected_checksum="0123456789abcdef")


def test_corrupt_file_is_value_error(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(bytes(range(256)) * 8)
    with pytest.raises(ValueError, match="corrupt"):
        load_reference(garbage)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(PACKAGE_REFERENCE.read_bytes()[:-100])
    with pytest.raises(ValueError, match="corrupt"):
        load_reference(truncated)
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="corrupt"):
        load_reference(empty)


def test_incomplete_or_wrong_version_file(tmp_path, ref):
    missing_key = tmp_path / "missing.npz"
    np.savez(missing_key, states=ref.states, metadata=np.array(json.dumps(ref.metadata)))
    with pytest.raises(ValueError, match="corrupt or incomplete"):
        load_reference(missing_key)
    old = tmp_path / "old.npz"
    meta = dict(ref.metadata, format_version=FORMAT_VERSION + 1)
    np.savez(
        old, states=ref.states, actions=ref.actions, qpos=ref.qpos, qvel=ref.qvel,
        metadata=np.array(json.dumps(meta)),
    )  # fmt: skip
    with pytest.raises(ValueError, match="format version"):
        load_reference(old)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="lorm reference build"):
        load_reference(tmp_path / "nope.npz")


def test_save_load_round_trip(tmp_path, ref):
    sym = ref.symmetrized()
    path = sym.save(tmp_path / "sub" / "ref.npz")
    back = load_reference(path, expected_checksum=robot_checksum("webots"))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(sym, name))
    assert back.metadata.pop("written_with") == environment_versions()  # processor, versions
    assert back.metadata == dict(sym.metadata, format_version=FORMAT_VERSION)
    assert [p.name for p in path.parent.iterdir()] == ["ref.npz"]  # no temporary left behind


def test_bad_shapes_and_nan_are_refused(ref):
    with pytest.raises(ValueError, match="states"):
        ReferenceMotion(ref.states[:17], ref.actions, ref.qpos, ref.qvel, ref.metadata)
    bad = ref.qvel.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="qvel"):
        ReferenceMotion(ref.states, ref.actions, ref.qpos, bad, ref.metadata)


def test_record_reference_reproduces_shipped_file(ref, assert_same_recording):
    from lorm.reference.record import record_reference

    rec = record_reference()
    assert_same_recording(rec, ref, ARRAYS)
    assert dict(rec.metadata, format_version=FORMAT_VERSION) == ref.metadata


def test_the_reference_does_not_depend_on_the_evaluation():
    """lorm.reference is below lorm.evaluation: importing it loads no evaluation module."""
    import subprocess
    import sys

    code = ("import sys, lorm.reference.record, lorm.reference.commanded, lorm.reference.motion; "
            "print([m for m in sys.modules if m.startswith('lorm.evaluation')])")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
