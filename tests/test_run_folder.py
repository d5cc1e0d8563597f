"""The run-folder format (lorm.run_folder): one module names its files and reads them."""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

import lorm
import lorm.utils
from lorm import run_folder as rf

SRC = Path(lorm.__file__).resolve().parent


def test_no_other_module_spells_the_run_files():
    names = (*rf.RUN_FILES, *rf.RESUME_FILES, rf.MODEL, rf.OBS_NORM, rf.EVAL_CACHE, rf.CHECKPOINTS)
    pattern = re.compile("|".join(rf'["\']{re.escape(n)}["\']' for n in names))
    offenders = [
        f"{p.relative_to(SRC)}:{i}"
        for p in sorted(SRC.rglob("*.py"))
        if p.name != "run_folder.py"
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if pattern.search(line)
    ]
    assert offenders == [], "use the names of lorm.run_folder"


def test_read_run_config(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a training run folder"):
        rf.read_run_config(tmp_path)
    assert not rf.is_run(tmp_path)
    for text, reason in (("{not json", "Expecting"), ("[1, 2]", "no 'env' and 'train' tables"),
                         ('{"env": {}}', "no 'env' and 'train' tables")):  # fmt: skip
        (tmp_path / rf.CONFIG).write_text(text)
        assert rf.is_run(tmp_path)
        with pytest.raises(rf.CorruptRunConfig, match="is corrupt") as err:
            rf.read_run_config(tmp_path)
        assert isinstance(err.value, ValueError) and reason in err.value.reason
    (tmp_path / rf.CONFIG).write_bytes(b"\xff\xfe")
    with pytest.raises(ValueError, match="is corrupt"):
        rf.read_run_config(tmp_path)
    record = {"env": {"task": "fast"}, "train": {"seed": 1}, "command": ["lorm", "train"]}
    rf.write_run_config(tmp_path, record)
    assert rf.read_run_config(tmp_path) == record


def _checkpoint(run: Path, steps: int, complete: bool = True) -> Path:
    path = rf.checkpoints_dir(run) / rf.checkpoint_name(steps)
    path.mkdir(parents=True)
    (path / rf.MODEL).write_bytes(b"not checked here")
    if complete:
        np.savez(path / rf.OBS_NORM, mean=np.zeros(0), var=np.zeros(0))
    return path


def test_checkpoint_names_and_listing(tmp_path):
    assert rf.checkpoint_name(2048) == "000000002048"
    assert rf.list_checkpoints(tmp_path) == {} and rf.latest_checkpoint(tmp_path) is None
    a = _checkpoint(tmp_path, 1024)
    b = _checkpoint(tmp_path, 3072)
    _checkpoint(tmp_path, 2048, complete=False)
    (rf.checkpoints_dir(tmp_path) / "12abc").mkdir()
    rf.temp_checkpoint_dir(tmp_path, 4096).mkdir()
    assert rf.list_checkpoints(tmp_path) == {1024: a, 3072: b}
    assert rf.is_checkpoint(a) and not rf.is_checkpoint(tmp_path)
    stale = rf.stale_temp_checkpoints(tmp_path)
    assert len(stale) == 1 and stale[0].name.startswith(".tmp-000000004096-")
    rf.write_latest(tmp_path, 3072, b)
    assert json.loads((tmp_path / rf.LATEST).read_text()) == {"steps": 3072, "path": b.name}
    assert rf.has_latest(tmp_path)


def test_progress_round_trip(tmp_path):
    assert rf.read_progress(tmp_path) == []
    rows = [(1024, 1.5, -3.25, 100.0, 0.125, 2000.0), (2048, 3.0, 1.0, 120.0, 0.25, 2100.0)]
    for row in rows:
        rf.append_progress(tmp_path, row)
    text = (tmp_path / rf.PROGRESS).read_text()
    assert text.splitlines()[0] == ",".join(rf.PROGRESS_FIELDS)
    with open(tmp_path / rf.PROGRESS, "a") as fh:
        fh.write("3072,4.5")  # a line cut short by a killed run
    read = rf.read_progress(tmp_path)
    assert [tuple(r[k] for k in rf.PROGRESS_FIELDS) for r in read] == rows
    rf.truncate_progress(tmp_path, 1024)
    assert (tmp_path / rf.PROGRESS).read_text() == "".join(text.splitlines(True)[:2])


def test_clean_run_removes_only_run_files(tmp_path):
    for name in rf.RUN_FILES:
        (tmp_path / name).write_text("x")
    _checkpoint(tmp_path, 1024)
    rf.tensorboard_dir(tmp_path).mkdir()
    (tmp_path / "notes.txt").write_text("mine")
    assert rf.run_leftovers(tmp_path) == [*rf.RUN_FILES, *rf.RUN_DIRS]
    rf.clean_run(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 23
model\t\t: 1
model name\t: AMD EPYC
stepping\t: 2

processor\t: 1
cpu family\t: 99
model name\t: Other
"""


@pytest.mark.parametrize(
    "text, want",
    [
        (CPUINFO, "AMD EPYC (family 23, model 1, stepping 2)"),
        ("model name\t: Intel(R) Xeon(R) Processor\n", "Intel(R) Xeon(R) Processor"),
    ],
)
def test_cpu_model_names_the_processor_kind(monkeypatch, text, want):
    """Run folders and policy records name the processor by model name, family, model and
    stepping (the first processor's): one model name covers several processor generations."""
    monkeypatch.setattr(lorm.utils, "open", lambda *a, **k: io.StringIO(text), raising=False)
    assert lorm.utils.cpu_model() == want
