"""The ``ray`` backend of ``lorm experiment run``: every (variant, seed) run is one Ray task.

A task trains its run (resumed from the checkpoints the driver sends, or from scratch) and
evaluates it in a temporary folder on whichever node Ray picks, and returns the whole run folder
as one archive, which the driver writes into the experiment's folder: the nodes need no shared
file system, and the folders and tables are the local backend's. Each task asks Ray for the cores
its training uses (:attr:`lorm.experiments.jobs.RunJob.cpus`), so a node runs as many runs at
once as it has room for.

Training is deterministic for a given config and seed, so a run gives the same policy and the
same metrics on any node, provided the node runs the same code: every task reports a digest of
its ``lorm`` package (:func:`code_digest`) and a run from a different one is refused.

A cluster (see README, "Run the experiments on a cluster")::

    ray start --head --port 6379                    # on the head node
    ray start --address HEAD:6379                   # on every other node
    lorm experiment run NAME --seeds 0 1 2 --backend ray --address HEAD:6379

Every node needs lorm, the same version, installed with its dependencies (``pip install
'lorm[cluster]'``, or ``pip install -e '.[cluster]'`` from the same commit). Ray is imported only
here, so the local backend needs no Ray.
"""

from __future__ import annotations

import hashlib
import io
import shutil
import tarfile
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import lorm
from lorm.experiments.jobs import RunJob, execute_job

PACKAGE_DIR = Path(lorm.__file__).resolve().parent
_SKIPPED = (".lock", ".tmp-")  # the run lock and files being written are not sent


def code_digest() -> str:
    """SHA-256 of the ``lorm`` package's code and data that shape a run: every ``.py`` file and
    the reference files in ``lorm/data`` (not the shipped policies), by relative path."""
    digest = hashlib.sha256()
    files = sorted(PACKAGE_DIR.rglob("*.py")) + sorted(PACKAGE_DIR.glob("data/*.npz"))
    for path in files:
        if "__pycache__" in path.parts:
            continue
        digest.update(str(path.relative_to(PACKAGE_DIR)).encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def pack(folder: Path) -> bytes:
    """A run folder as a gzip'd tar archive (without its lock and half-written files)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for path in sorted(folder.rglob("*")):
            if path.is_file() and not path.name.startswith(_SKIPPED):
                tar.add(path, arcname=str(path.relative_to(folder)), recursive=False)
    return buffer.getvalue()


def unpack(archive: bytes, folder: Path) -> None:
    """Replace ``folder`` with the contents of a :func:`pack` archive: they are extracted beside
    it and renamed into place, so a driver killed meanwhile leaves the previous folder."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".tmp-{folder.name}."))
    try:
        with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
            tar.extractall(staging, filter="data")
        if folder.exists():
            old = folder.with_name(f".tmp-old-{folder.name}")
            shutil.rmtree(old, ignore_errors=True)
            folder.rename(old)
            staging.rename(folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            staging.rename(folder)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def run_task(job: RunJob, archive: bytes | None) -> tuple[str, bytes]:
    """The Ray task: do the job (:func:`lorm.experiments.jobs.execute_job`) in a temporary
    copy of its run folder; return (this node's :func:`code_digest`, the folder packed)."""
    with tempfile.TemporaryDirectory(prefix="lorm-run-") as tmp:
        run_dir = Path(tmp) / "run"
        if archive is not None:
            unpack(archive, run_dir)
        execute_job(job, run_dir)
        return code_digest(), pack(run_dir)


def import_ray():
    """The ray module, or a one-line error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RuntimeError(
            "--backend ray needs Ray: pip install 'lorm[cluster]' (or pip install 'ray>=2.9')"
        ) from None
    return ray


def run_on_ray(
    jobs: Sequence[tuple[str, RunJob, Path]],
    address: str | None = None,
    log: Callable[[str], None] = print,
) -> None:
    """Do every ``(tag, job, run_dir)`` as a Ray task and write each finished run into its
    ``run_dir``, as the tasks finish. Connects to the cluster at ``address`` (``auto``: the one
    running on this machine) unless Ray is initialized already; without an address, Ray's own
    default (``RAY_ADDRESS``, else the cluster last started here, else a new local instance). A task that fails raises here, after the
    runs that did finish were written."""
    ray = import_ray()
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    task = ray.remote(run_task)
    mine = code_digest()
    pending = {}
    for tag, job, run_dir in jobs:
        archive = pack(run_dir) if run_dir.exists() else None
        ref = task.options(num_cpus=job.cpus, max_retries=0).remote(job, archive)
        pending[ref] = (tag, run_dir)
    log(f"ray: {len(pending)} runs sent to {ray.cluster_resources().get('CPU', 0):g} cores")
    failures = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        tag, run_dir = pending.pop(done[0])
        try:
            digest, archive = ray.get(done[0])
        except Exception as exc:  # a task's error, re-raised by ray.get
            failures.append(f"{tag}: {type(exc).__name__}: {str(exc).splitlines()[0]}")
            log(f"{tag}: failed on ray")
            continue
        if digest != mine:
            failures.append(
                f"{tag}: the worker runs other lorm code (digest {digest[:12]}, here "
                f"{mine[:12]}); install the same lorm on every node"
            )
            continue
        unpack(archive, run_dir)
        log(f"{tag}: done on ray")
    if failures:
        raise RuntimeError(f"{len(failures)} ray runs failed: " + "; ".join(failures))
