"""Small shared helpers: atomic file writes, version records and torch's thread count."""

from __future__ import annotations

import hashlib
import os
import platform
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path


@contextmanager
def atomic_output(path: Path | str, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path in the same folder as ``path``; on success it is renamed to ``path``
    (readers never see a half-written file, even if the writer is killed), on error removed.

    ``suffix`` lets writers that pick a format by extension (numpy, ffmpeg) see the right one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_bytes(path: Path | str, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`)."""
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: Path | str, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def file_sha256(path: Path | str) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with torch's intra-op thread count at ``n`` (restored after); nothing to do
    when torch is not loaded. For a network called on one observation at a time: torch's other
    threads find nothing to share and wait spinning, taking the cores the physics runs on
    (docs/RESULTS.md "Run v39": two evaluations at once on 2 cores, 17 s each with one thread,
    not done after 150 s with torch's default two)."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def cpu_model() -> str:
    """The processor's model name and, where ``/proc/cpuinfo`` gives them, its family, model and
    stepping (``AMD EPYC (family 23, model 1, stepping 2)``), else what :mod:`platform` knows.
    Training is deterministic per seed on one kind of processor, not across kinds: results record
    it. The name alone does not tell processor generations apart (machines here that all called
    themselves "AMD EPYC" ran the same physics at speeds 2.5x apart)."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if not line.strip():  # the first processor's block is enough
                    break
                key, _, value = line.partition(":")
                fields.setdefault(key.strip(), value.strip())
    except OSError:
        pass
    name = fields.get("model name")
    if not name:
        return platform.processor() or platform.machine() or "unknown"
    ids = [
        f"{label} {fields[key]}"
        for label, key in (("family", "cpu family"), ("model", "model"), ("stepping", "stepping"))
        if fields.get(key)
    ]
    return f"{name} ({', '.join(ids)})" if ids else name


def environment_versions() -> dict[str, str]:
    """Versions of Python, lorm and its main dependencies, and the processor, for run folders and
    results."""
    out = {"python": platform.python_version(), "platform": platform.platform(), "cpu": cpu_model()}
    for pkg in ("lorm", "mujoco", "gymnasium", "stable-baselines3", "torch", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out
