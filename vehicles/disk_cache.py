"""Controller designs and envelopes kept on disk between runs.

Designing a vehicle (trims at every scheduled speed for every rotor-out configuration, an LQI
for each, vehicles.configurations) and finding its envelopes (vehicles.envelope) is float64
work that every ``det run`` repeats before its first branch: 80 s for the octocopter (designs
70 s, envelopes 10 s) on the project's 2-core machine (2026-12-24), of a set-up of 87 s; the
electric quadrotor's set-up is 27 s with its design, 18 s without. The result depends only on
the vehicle's numbers, the code that designs and the numerical libraries, so it is kept under ``$UAM_DET_CACHE/designs/`` (default
``~/.cache/uam-det``), keyed by the SHA-256 of the VehicleSpec's repr, of the sources of
``sim_jax`` and ``vehicles``, and of the NumPy, SciPy and JAX versions: a changed number, an
edited model file or an upgraded library designs afresh. A file that cannot be read (a partial
write elsewhere, another version's pickle) is designed again and overwritten; one that cannot be
written only costs the next run its design. Files are written whole or not at all (a temporary
file renamed into place). Every edit of the code and every design variant adds files (an
octocopter's designs are ~8 MB), so after each write the least recently used ones beyond
:data:`MAX_BYTES` are removed (a read marks a file used).
"""
from __future__ import annotations

import hashlib
import os
import pickle
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import TypeVar

import jax
import numpy as np
import scipy

import sim_jax
import vehicles

T = TypeVar("T")
MAX_BYTES = 1 << 30  # designs kept on disk, at most [bytes]: ~100 octocopter variants
_HELD: set[Path] = set()  # the locks this process holds (_turn)


def cache_dir() -> Path:
    """The project's cache folder: ``$UAM_DET_CACHE``, default ``~/.cache/uam-det``."""
    return Path(os.environ.get("UAM_DET_CACHE") or Path.home() / ".cache" / "uam-det")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """The digest of the sources of sim_jax and vehicles (source_digest)."""
    return source_digest(tuple(Path(p.__file__).parent for p in (sim_jax, vehicles)))


def source_digest(roots: tuple[Path, ...]) -> str:
    """SHA-256 of the NumPy, SciPy and JAX versions and of every .py file under ``roots`` (its
    path and bytes, in path order)."""
    h = hashlib.sha256(f"numpy {np.__version__} scipy {scipy.__version__} jax {jax.__version__}".encode())
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def cached(kind: str, spec, compute: Callable[[], T]) -> T:
    """``compute()`` for the vehicle ``spec`` (a frozen dataclass: its repr names every number),
    from the disk where an earlier run of the same code kept it. Processes that ask for the same
    vehicle's ``kind`` at once (two test workers, two studies) take turns: the second reads what
    the first designed instead of designing it too."""
    key = hashlib.sha256(f"{kind}\n{spec!r}\n{code_digest()}".encode()).hexdigest()[:24]
    path = cache_dir() / "designs" / f"{spec.name}-{kind}-{key}.pkl"
    with _turn(path.parent / f"{spec.name}-{kind}.lock"):
        return _read_or_compute(path, compute)


@contextmanager
def _turn(lock: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on the file ``lock`` (POSIX flock); where the folder
    cannot be written or flock does not exist, go on without one (a design done twice). A
    process already holding it goes on (a design computed inside another of the same kind)."""
    try:
        import fcntl

        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
    except (ImportError, OSError):
        yield
        return
    if lock in _HELD:
        os.close(fd)
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        _HELD.add(lock)
        yield
    finally:
        _HELD.discard(lock)
        os.close(fd)  # closing releases the lock


def _read_or_compute(path: Path, compute: Callable[[], T]) -> T:
    try:
        with path.open("rb") as f:
            value = pickle.load(f)
        os.utime(path)  # used: the last to be pruned
        return value
    except Exception:  # absent, partial, or another version's: design afresh  # noqa: BLE001
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    except OSError:
        return value
    try:
        with os.fdopen(fd, "wb") as f:
            pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
        prune(path.parent, keep=path)
    except OSError:
        Path(tmp).unlink(missing_ok=True)
    return value


def prune(folder: Path, keep: Path) -> None:
    """Remove the least recently used ``*.pkl`` of ``folder`` until the rest fit in
    :data:`MAX_BYTES`, never ``keep``; a file another process removed first is skipped."""
    files = []
    for p in folder.glob("*.pkl"):
        try:
            st = p.stat()
        except OSError:
            continue
        files.append((st.st_mtime, st.st_size, p))
    total = sum(size for _, size, _ in files)
    for _, size, p in sorted(files, key=lambda f: f[0]):
        if total <= MAX_BYTES:
            break
        if p != keep:
            p.unlink(missing_ok=True)
            total -= size
