"""Checks run before any work: inputs readable, outputs writable, named by their flag.

A run that can only fail at its end (an unwritable ``--rerun``, a ``--cache-dir`` that is
a file) fails here, in a second, with the flag and the path in the message.
"""

from __future__ import annotations

import os
from pathlib import Path

from sim.files import directory_problem


def _probe_directory(directory: Path, flag: str, what: str) -> None:
    problem = directory_problem(directory)
    if problem:
        raise ValueError(f"{flag} {what}: {directory} is {problem}")


def check_output_file(path: str | Path, flag: str) -> Path:
    """``path`` can be written (its folder exists or can be made and is writable; it is not a folder)."""
    if str(path).strip() in ("", "."):
        raise ValueError(f"{flag}: an empty path; give a file name")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path} is a directory; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{flag} {path} exists and is not writable")
    _probe_directory(path.parent, flag, str(path))
    return path


def check_track_and_output(track: str, output: str | Path | None) -> None:
    """A MuJoCo tool's ``--track`` loads and its ``--output`` (if given) can be written; ValueError
    naming which is wrong (``models.TrackError`` is one)."""
    import models

    models.load_track(track)
    if output:
        check_output_file(output, "--output")


def check_output_dir(path: str | Path, flag: str) -> Path:
    """``path`` is, or can be made, a writable directory."""
    if str(path).strip() == "":
        raise ValueError(f"{flag}: an empty path; give a directory")
    path = Path(path)
    _probe_directory(path, flag, str(path))
    return path


def check_input_file(path: str | Path, flag: str) -> Path:
    """``path`` is an existing, readable regular file."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{flag}: no such file {path}")
    if not path.is_file():
        raise ValueError(f"{flag} {path} is not a regular file")
    if not os.access(path, os.R_OK):
        raise ValueError(f"{flag} {path} is not readable")
    return path
