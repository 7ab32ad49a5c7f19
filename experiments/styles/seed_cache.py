"""Finished seeds of ``apprentice reproduce styles``, kept so that a rerun resumes where it stopped.

A (setting, style) task runs its seeds one after another (an hour or more at the full size);
each seed's runs depend on that seed alone (its demonstrations are drawn from it, the rest of
the task is fixed), so a finished seed is a unit that can be kept. The worker sends it to the
driver (:class:`SeedDone`, through the progress queue), the driver writes it atomically to
``OUT/.styles-runs/`` and a rerun of the same command takes it from there.

A kept seed is reused only under the same options and the same code: its file name carries a
digest of every option a run's numbers depend on and of the packages' sources, so after any
change of either the seed is run again (a stale result is worse than a slow one).
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from experiments.output import atomic_write_text

ROOT = Path(__file__).resolve().parents[2]
_SOURCES = ("models", "sim", "abstraction", "learning", "experiments")
_DIR = ".styles-runs"


@dataclass(frozen=True)
class SeedDone:
    """One seed of a (setting, style) task, finished: its rows and, on the discrete racetrack,
    whether the policy fit test flagged the demonstrator's own policy at each n."""

    setting: str
    style: str
    seed: int
    tag: str
    rows: list
    own: list


@functools.lru_cache(maxsize=1)  # once per process: every (setting, style) task's tag needs it
def _source_digest() -> str:
    h = hashlib.sha1()
    for package in _SOURCES:
        for path in sorted((ROOT / package).rglob("*.py")):
            h.update(path.relative_to(ROOT).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def options_tag(args, setting: str, ns: list[int]) -> str:
    """The digest a seed's file carries: the options its numbers depend on, and the code."""
    options = {"track": args.track, "n": list(ns), "methods": list(args.methods)}
    if getattr(args, "unvisited_cost", None) is not None:  # absent: the tags of runs made before the option
        options["unvisited_cost"] = args.unvisited_cost
    if setting == "racetrack":
        options["demo_length"] = args.demo_length
    else:
        options.update(episodes=args.episodes, demonstrator=args.demonstrator, samples=args.samples)
    text = json.dumps([setting, options, _source_digest()], sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def seed_file(cache: Path, setting: str, style: str, seed: int, tag: str) -> Path:
    return cache / f"{setting}-{style}-seed{seed}-{tag}.json"


def cache_dir(out: Path) -> Path:
    return out / _DIR


def load(cache: Path | None, setting: str, style: str, seeds: int, tag: str) -> dict[int, SeedDone]:
    """The kept seeds of a task among ``range(seeds)``; a damaged file is run again."""
    done: dict[int, SeedDone] = {}
    if cache is None:
        return done
    for seed in range(seeds):
        path = seed_file(cache, setting, style, seed, tag)
        if not path.exists():
            continue
        try:
            kept = json.loads(path.read_text())
            done[seed] = SeedDone(setting, style, seed, tag, list(kept["rows"]), list(kept["own"]))
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError):
            print(f"notice: unreadable finished seed {path}; running it again", file=sys.stderr)
    return done


def save(cache: Path | None, done: SeedDone) -> None:
    """Keep a finished seed (atomically: an interrupted write leaves no file)."""
    if cache is not None:
        atomic_write_text(seed_file(cache, done.setting, done.style, done.seed, done.tag),
                          json.dumps({"rows": done.rows, "own": done.own}))
