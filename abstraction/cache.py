"""On-disk cache of estimated models: one ``.npz`` per key, written atomically.

The key is the SHA-256 of a canonical JSON of everything that determines the estimate
(simulator settings, sampler settings, number of samples, seed, prior, format version),
so a changed setting can never load a stale model. The default directory is
``$APPRENTICE_CACHE_DIR`` or ``runs/cache`` (git-ignored).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from sim.files import atomic_write_bytes

FORMAT = "apprentice.model/3"  # bumped whenever the stored arrays or the draws change


def default_cache_dir() -> Path:
    return Path(os.environ.get("APPRENTICE_CACHE_DIR", "runs/cache"))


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


def load_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The arrays and meta of a cache file, or None if it is missing or not ours (a
    truncated or foreign file is ignored and recomputed rather than trusted)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["format"]) != FORMAT:
                return None
            arrays = {k: z[k] for k in z.files if k not in ("format", "meta")}
            meta = json.loads(str(z["meta"]))
    except (OSError, ValueError, KeyError, EOFError):
        return None
    return arrays, meta
