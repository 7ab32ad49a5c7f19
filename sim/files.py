"""Atomic file writes: a temporary file in the target folder, flushed to disk, then a rename.

An interrupted run never leaves a half-written output behind: readers see the old file or
the whole new one. ``sim``, ``abstraction`` and ``experiments`` all write through these.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def umask_mode(mode: int = 0o666) -> int:
    """``mode`` with the process umask applied (what ``open()`` would give a new file)."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def publish(tmp: str | Path, path: str | Path) -> Path:
    """Rename a finished temporary file to ``path`` with the umask's mode.

    ``tempfile.mkstemp`` creates files readable by the owner only; an output should get
    the mode any other new file of the user gets.
    """
    os.chmod(tmp, umask_mode())
    os.replace(tmp, path)
    return Path(path)


def directory_problem(directory: str | Path) -> str | None:
    """Create ``directory`` if needed and prove a file can be made in it: None if so, else why not
    (for a check before the work, so that a run does not fail only at its save)."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        return "not a directory"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=directory)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        return f"not writable ({exc.strerror or exc})"
    return None


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            # without the fsync a crash after the rename can leave an empty file under the new name
            os.fsync(fh.fileno())
        publish(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))
