"""ASCII racetrack maps: the one character set, loading and validation.

Character set (one character per cell, every row the same length):

    ``.``  road
    ``#``  off-road / wall
    ``S``  start cell (road)
    ``F``  finish cell (road)

Lines starting with ``;`` are comments and are ignored, as are trailing blank lines.

Coordinates: a cell is ``(x, y)`` with ``x`` the column counted from the left and
``y`` the row counted from the *bottom* of the map, so that ``+x`` is right and ``+y``
is up, as in the MuJoCo world built from the same map.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROAD, WALL, START, FINISH = ".", "#", "S", "F"
CHARSET = frozenset({ROAD, WALL, START, FINISH})

TRACKS_DIR = Path(__file__).resolve().parent / "tracks"


class TrackError(ValueError):
    """A map that cannot be a racetrack; the message says where."""


@dataclass(frozen=True)
class Track:
    """A validated racetrack map.

    ``grid[y, x]`` holds the character of cell ``(x, y)`` (row 0 is the bottom row).
    ``road_cells`` lists every road cell (start and finish included) in a fixed order
    (by ``y`` then ``x``); that order is the cell index used by the discrete state space.
    """

    name: str
    grid: np.ndarray  # (height, width) array of single characters, y up
    road_cells: tuple[tuple[int, int], ...]
    start_cells: tuple[tuple[int, int], ...]
    finish_cells: tuple[tuple[int, int], ...]
    _cell_index: dict = field(repr=False, compare=False, default_factory=dict)

    @property
    def width(self) -> int:
        return int(self.grid.shape[1])

    @property
    def height(self) -> int:
        return int(self.grid.shape[0])

    @property
    def road(self) -> np.ndarray:
        """Boolean (height, width) mask of road cells, indexed ``[y, x]``."""
        return self.grid != WALL

    def is_road(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height and self.grid[y, x] != WALL

    def is_finish(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height and self.grid[y, x] == FINISH

    def cell_index(self, cell: tuple[int, int]) -> int:
        """Position of a road cell in ``road_cells``; KeyError if it is not road."""
        return self._cell_index[tuple(cell)]

    def lines(self) -> list[str]:
        """The map as text rows, top row first (as in the file)."""
        return ["".join(row) for row in self.grid[::-1]]

    def __str__(self) -> str:
        return "\n".join(self.lines())

    def refined(self, resolution: int) -> "Track":
        """The map with every cell split into ``resolution`` x ``resolution`` cells of its kind
        (named ``NAME@Rx``); ``resolution`` 1 returns the map itself."""
        if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 1:
            raise ValueError(f"resolution must be an integer >= 1 (cells per map cell and axis), got {resolution!r}")
        if resolution == 1:
            return self
        lines = ["".join(c * resolution for c in line) for line in self.lines() for _ in range(resolution)]
        return parse_track("\n".join(lines), name=f"{self.name}@{resolution}x")


def parse_track(text: str, name: str = "<string>") -> Track:
    """Parse and validate a map given as text; raises TrackError naming the bad place."""
    rows: list[tuple[int, str]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip("\r\n")
        if line.startswith(";"):
            continue
        rows.append((lineno, line))
    while rows and not rows[-1][1].strip():
        rows.pop()
    while rows and not rows[0][1].strip():
        rows.pop(0)
    if not rows:
        raise TrackError(f"{name}: the map is empty")
    width = len(rows[0][1])
    for lineno, line in rows:
        if len(line) != width:
            raise TrackError(
                f"{name}: line {lineno} has {len(line)} characters, expected {width} "
                "(rows must all be the same length)"
            )
        for col, ch in enumerate(line):
            if ch not in CHARSET:
                raise TrackError(
                    f"{name}: unknown character {ch!r} at line {lineno}, column {col + 1} "
                    f"(allowed: '.' road, '#' wall, 'S' start, 'F' finish)"
                )
    top_down = np.array([list(line) for _, line in rows], dtype="<U1")
    grid = top_down[::-1].copy()  # y up
    height = grid.shape[0]

    def where(ch: str) -> list[tuple[int, int]]:
        ys, xs = np.nonzero(grid == ch)
        return sorted(zip(xs.tolist(), ys.tolist()), key=lambda c: (c[1], c[0]))

    starts, finishes = where(START), where(FINISH)
    if not starts:
        raise TrackError(f"{name}: no start cell ('S')")
    if not finishes:
        raise TrackError(f"{name}: no finish cell ('F')")
    ys, xs = np.nonzero(grid != WALL)
    road = sorted(zip(xs.tolist(), ys.tolist()), key=lambda c: (c[1], c[0]))

    # The finish must be reachable from every start through 4-connected road cells.
    road_set = set(road)
    finish_set = set(finishes)
    for start in starts:
        seen = {start}
        queue = deque([start])
        found = False
        while queue:
            x, y = queue.popleft()
            if (x, y) in finish_set:
                found = True
                break
            for nxt in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
                if nxt in road_set and nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
        if not found:
            lineno = rows[height - 1 - start[1]][0]
            raise TrackError(
                f"{name}: no finish cell is reachable by road from the start at "
                f"line {lineno}, column {start[0] + 1}"
            )
    index = {cell: i for i, cell in enumerate(road)}
    return Track(
        name=name,
        grid=grid,
        road_cells=tuple(road),
        start_cells=tuple(starts),
        finish_cells=tuple(finishes),
        _cell_index=index,
    )


def available_tracks() -> list[str]:
    """Names of the tracks shipped in ``models/tracks``."""
    return sorted(p.stem for p in TRACKS_DIR.glob("*.txt"))


def load_track(name_or_path: str | Path) -> Track:
    """Load a shipped track by name (``racetrack-1``) or a map file by path, validated."""
    path = Path(name_or_path)
    if not path.suffix and not path.exists():
        candidate = TRACKS_DIR / f"{name_or_path}.txt"
        if not candidate.exists():
            raise TrackError(
                f"unknown track {str(name_or_path)!r}; shipped tracks: "
                f"{', '.join(available_tracks()) or 'none'}"
            )
        path = candidate
    if not path.exists():
        raise TrackError(f"track file {str(path)!r} does not exist")
    if not path.is_file():
        raise TrackError(f"track file {str(path)!r} is not a regular file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise TrackError(f"track file {str(path)!r} is not a text map (byte {exc.start} is not UTF-8)") from None
    except OSError as exc:
        raise TrackError(f"track file {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    return parse_track(text, name=path.stem)
