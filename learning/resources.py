"""A resource guard: estimate the memory and time of a job from its sizes before starting it.

A job that cannot fit in the machine's free memory is refused at once with its size, the
estimate and the flag that overrides the check, instead of growing until the kernel kills
it. The per-item costs are measured peak resident sizes of the code that does the work
(rounded up), so the estimate is an order of magnitude, not a promise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

# Measured on gridworld(512, 16) (peak RSS over the interpreter's baseline): about 1 KB
# per state for the sparse transitions, features and their temporaries.
GRIDWORLD_BYTES_PER_STATE = 1_200
GRIDWORLD_BYTES_PER_FEATURE_ENTRY = 24  # one CSR entry per state of a region feature
GRIDWORLD_SECONDS_PER_STATE = 3e-6
BASELINE_BYTES = 150 * 2**20  # the interpreter, numpy, scipy


class ResourceLimitError(ValueError):
    """A job would not fit in the machine's free memory (the message says how to override)."""


@dataclass(frozen=True)
class Cost:
    """The estimated peak memory (bytes) and run time (seconds) of a job named ``what``."""

    what: str
    size: str
    bytes: float
    seconds: float

    def describe(self) -> str:
        return f"{self.what} ({self.size}) needs about {format_bytes(self.bytes)} and {format_seconds(self.seconds)}"


def format_bytes(n: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{int(n)} B"


def format_seconds(s: float) -> str:
    if s >= 86_400:
        return f"{s / 86_400:.1f} days"
    if s >= 3_600:
        return f"{s / 3_600:.1f} h"
    if s >= 60:
        return f"{s / 60:.1f} min"
    return f"{s:.1f} s"


def available_memory() -> int | None:
    """Bytes the kernel can give without swapping (``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def require_fits(cost: Cost, override: str, available: int | None = None) -> None:
    """Raise :class:`ResourceLimitError` if ``cost`` exceeds the free memory.

    ``override`` names what lifts the check (a CLI flag or a keyword argument); it is
    quoted in the message. ``available`` defaults to :func:`available_memory`.
    """
    free = available_memory() if available is None else available
    if free is None or cost.bytes <= free:
        return
    raise ResourceLimitError(f"{cost.describe()}, but only {format_bytes(free)} of memory is free; "
                             f"make it smaller, or pass {override} to try anyway")


def gridworld_cost(size: int, regions: int) -> Cost:
    """The cost of building ``learning.domains.gridworld(size, regions)`` (section 7.1's grid)."""
    if size < 1 or regions < 1:
        raise ValueError(f"a gridworld needs size >= 1 and regions >= 1, got {size} and {regions}")
    states = size * size
    return Cost("a gridworld", f"{size}x{size} = {states:,} states, {regions:,} regions",
                BASELINE_BYTES + states * (GRIDWORLD_BYTES_PER_STATE + GRIDWORLD_BYTES_PER_FEATURE_ENTRY),
                states * GRIDWORLD_SECONDS_PER_STATE)

