"""On-disk cache of estimated models: one ``.npz`` per key, written atomically.

The key is the SHA-256 of a canonical JSON of everything that determines the estimate
(simulator settings, sampler settings, number of samples, seed, prior, format version),
so a changed setting can never load a stale model. The default directory is
``$APPRENTICE_CACHE_DIR`` or ``runs/cache`` (git-ignored).

A file that cannot be read back whole (truncated, flipped bytes, a missing array, rows
that are not probabilities) is moved aside to ``<name>.corrupt`` with a one-line notice and
the model is recomputed. :func:`claim` is an exclusive lock per key, so a second process
asking for a model another one is estimating waits for it and loads the result.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import json
import logging
import os
import time
import zipfile
import zlib
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import scipy.sparse as sp

from sim.files import atomic_write_bytes, directory_problem

FORMAT = "apprentice.model/3"  # bumped whenever the stored arrays or the draws change
log = logging.getLogger("apprentice.cache")


class CorruptCache(ValueError):
    """A cache file that exists but cannot be trusted (the message says why)."""


def default_cache_dir() -> Path:
    """``$APPRENTICE_CACHE_DIR``, or ``runs/cache`` when it is unset or empty (``Path("")`` would be
    the working directory, and models would land beside the user's files)."""
    return Path(os.environ.get("APPRENTICE_CACHE_DIR") or "runs/cache")


def cache_key(settings: dict[str, Any]) -> str:
    text = json.dumps({"format": FORMAT, **settings}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def cache_path(cache_dir: str | Path, track: str, settings: dict[str, Any]) -> Path:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in track)
    return Path(cache_dir) / f"model-{safe}-{cache_key(settings)}.npz"


def pack_csr(prefix: str, m: sp.csr_matrix) -> dict[str, np.ndarray]:
    m = sp.csr_matrix(m)
    return {f"{prefix}_data": m.data, f"{prefix}_indices": m.indices, f"{prefix}_indptr": m.indptr,
            f"{prefix}_shape": np.asarray(m.shape, dtype=np.int64)}


def unpack_csr(arrays, prefix: str) -> sp.csr_matrix:
    shape = tuple(int(v) for v in arrays[f"{prefix}_shape"])
    return sp.csr_matrix((arrays[f"{prefix}_data"], arrays[f"{prefix}_indices"], arrays[f"{prefix}_indptr"]), shape=shape)


def save_npz(path: str | Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write ``arrays`` and a JSON ``meta`` to ``path`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, format=np.array(FORMAT), meta=np.array(json.dumps(meta, sort_keys=True, default=str)), **arrays)
    atomic_write_bytes(path, buf.getvalue())
    return path


def read_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The arrays and meta of a cache file; None if it is missing or of another format
    version; :class:`CorruptCache` if it is there but unreadable."""
    path = Path(path)
    if not path.exists():
        return None
    if not path.is_file():
        raise CorruptCache(f"{path} is not a regular file")
    try:
        z = np.load(path, allow_pickle=False)
        if not hasattr(z, "files"):
            raise CorruptCache(f"{path} is a single array, not a model archive")
        with z:
            if "format" not in z.files or "meta" not in z.files:
                raise CorruptCache(f"{path} has no format/meta entry")
            if str(z["format"]) != FORMAT:
                return None  # an older layout: recomputed, and overwritten by the new one
            arrays = {k: z[k] for k in z.files if k not in ("format", "meta")}
            meta = json.loads(str(z["meta"]))
    except CorruptCache:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error, UnicodeDecodeError) as exc:
        raise CorruptCache(f"{path} cannot be read ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict):
        raise CorruptCache(f"{path}: its meta entry is not a JSON object")
    return arrays, meta


def check_csr(arrays: dict[str, np.ndarray], prefix: str, shape: tuple[int, int], *, stochastic: bool = False) -> None:
    """Raise :class:`CorruptCache` unless ``arrays`` hold a valid CSR matrix ``prefix`` of ``shape``
    (finite, non-negative entries; with ``stochastic``, rows summing to 1)."""
    need = [f"{prefix}_{k}" for k in ("data", "indices", "indptr", "shape")]
    missing = [k for k in need if k not in arrays]
    if missing:
        raise CorruptCache(f"missing arrays {missing}")
    data, indices, indptr = arrays[need[0]], arrays[need[1]], arrays[need[2]]
    stored = tuple(int(v) for v in np.ravel(arrays[need[3]]))
    if stored != tuple(shape):
        raise CorruptCache(f"{prefix} has shape {stored}, expected {tuple(shape)}")
    if indptr.shape != (shape[0] + 1,) or indptr[0] != 0 or np.any(np.diff(indptr) < 0) \
            or indptr[-1] != data.size or indices.size != data.size:
        raise CorruptCache(f"{prefix}: inconsistent row pointers")
    if indices.size and (indices.min() < 0 or indices.max() >= shape[1]):
        raise CorruptCache(f"{prefix}: column index out of range")
    if not np.all(np.isfinite(data)) or np.any(data < 0):
        bad = int(np.searchsorted(indptr, np.flatnonzero(~np.isfinite(data) | (data < 0))[0], side="right") - 1)
        raise CorruptCache(f"{prefix} row {bad} holds a NaN, infinite or negative entry")
    if stochastic:
        sums = np.bincount(np.repeat(np.arange(shape[0]), np.diff(indptr)), weights=data, minlength=shape[0])
        off = np.flatnonzero(np.abs(sums - 1.0) > 1e-6)
        if off.size:
            raise CorruptCache(f"{prefix} row {int(off[0])} sums to {sums[off[0]]:.6g}, not 1")


def quarantine(path: str | Path, reason: str) -> Path:
    """Move a corrupt cache file aside (``<name>.corrupt``) with a one-line notice; returns the new path."""
    path = Path(path)
    aside = path.with_name(path.name + ".corrupt")
    try:
        os.replace(path, aside)
    except OSError as exc:  # a read-only cache: recompute without touching the file
        log.warning("notice: corrupt model cache %s (%s); cannot move it aside (%s), recomputing",
                    path, reason, exc.strerror or exc)
        return path
    log.warning("notice: corrupt model cache %s (%s); moved to %s and recomputing", path, reason, aside.name)
    return aside


def load_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The arrays and meta of a cache file, or None if it is missing, of another version,
    or corrupt (a corrupt file is moved aside by :func:`quarantine`)."""
    try:
        return read_npz(path)
    except CorruptCache as exc:
        quarantine(path, str(exc).removeprefix(f"{path} ").removeprefix(f"{path}: "))
        return None


def check_cache_dir(directory: str | Path) -> Path:
    """Create ``directory`` if needed and prove it writable (ValueError naming it otherwise)."""
    problem = directory_problem(directory)
    if problem:
        raise ValueError(f"model cache directory {directory} is {problem}")
    return Path(directory)


@contextlib.contextmanager
def claim(path: str | Path, *, poll: float = 0.5) -> Iterator[bool]:
    """Hold an exclusive lock on the cache entry ``path`` (a ``.<name>.lock`` file beside it).

    Yields True if another process held it first (it was estimating this model: load the
    cache again before doing the work). The lock dies with its process, so a killed
    estimate never blocks the next run.
    """
    path = Path(path)
    lock = path.with_name(f".{path.name}.lock")
    with open(lock, "a+b") as fh:
        waited = False
        while True:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not waited:
                    log.warning("notice: another process is estimating %s; waiting for it", path.name)
                waited = True
                time.sleep(poll)
        try:
            yield waited
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
