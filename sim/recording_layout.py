"""The default blueprint of a racetrack recording, built from the runs it holds.

Rerun's entity filters accept a path or a path with a trailing ``/**``; a ``**`` in the
middle of a path matches nothing.  Every view here therefore lists its entities
explicitly, and ``view_queries`` exposes the lists so that a test can check each one
against the entities the recording logged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb


@dataclass
class RecordingContents:
    """What a recording holds, as the blueprint needs it."""

    runs: dict[str, list[int]] = field(default_factory=dict)  # label -> episodes, in logging order
    track_centre: tuple[float, float] = (0.0, 0.0)  # metres
    track_size: tuple[float, float] = (1.0, 1.0)  # metres
    logged: set[str] = field(default_factory=set)  # every entity path logged
    end_times: dict[str, float] = field(default_factory=dict)  # run path -> its last sim_time (seconds)

    def shown(self, expressions: list[str]) -> list[str]:
        """The expressions that match a logged entity (a view lists only what exists)."""
        return [e for e in expressions if any(matches(e, p) for p in self.logged)]


def run_path(label: str, episode: int) -> str:
    return f"/runs/{label}/{int(episode)}"


def eye_for_track(centre: tuple[float, float], size: tuple[float, float]) -> rrb.EyeControls3D:
    """A camera south of the track, tilted down, far enough that the whole map fits."""
    extent = max(size[0], size[1] * 1.3)
    cx, cy = centre
    return rrb.EyeControls3D(position=(cx, cy - 0.5 * extent, 0.62 * extent), look_target=(cx, cy - 0.04 * extent, 0.0),
                             eye_up=(0.0, 0.0, 1.0))


def _time_axis(contents: RecordingContents, runs: list[str]) -> rrb.TimeAxis:
    """The whole of the shown episodes on the ``sim_time`` axis (not a window around the cursor)."""
    end = max([contents.end_times.get(r, 0.0) for r in runs] + [1.0])
    return rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                                                 end=rrb.TimeRangeBoundary.absolute(seconds=1.02 * end)))


def _views(contents: RecordingContents, specs: list[tuple[type, str, str, list[str]]],
           runs: list[str] | None = None) -> list[rrb.View]:
    """The views of ``(class, origin, name, expressions)`` whose expressions match something;
    time series span the whole of ``runs``."""
    out = []
    for cls, origin, name, exprs in specs:
        shown = contents.shown(exprs)
        if shown:
            extra = {"axis_x": _time_axis(contents, runs)} if cls is rrb.TimeSeriesView and runs else {}
            out.append(cls(origin=origin, contents=shown, name=name, **extra))
    return out


def _per_run_views(contents: RecordingContents, label: str, episode: int) -> rrb.Container | None:
    base = run_path(label, episode)
    views = _views(contents, [
        (rrb.TimeSeriesView, base, f"{label} {episode}: velocity (cells/period)",
         [f"+ {base}/scalars/{n}" for n in ("vx", "vy", "speed")]),
        (rrb.TimeSeriesView, base, f"{label} {episode}: reward, return", [f"+ {base}/scalars/reward", f"+ {base}/scalars/return"]),
        (rrb.StateTimelineView, base, f"{label} {episode}: action", [f"+ {base}/action"]),
        (rrb.TimeSeriesView, base, f"{label} {episode}: discrete cell, state (index)",
         [f"+ {base}/discrete/cell", f"+ {base}/discrete/state"]),
    ], runs=[base])
    return rrb.Vertical(*views, name=label) if views else None


def _compare_views(contents: RecordingContents, labels: list[str], first: dict[str, int]) -> rrb.Container | None:
    runs = [run_path(l, first[l]) for l in labels]
    views = _views(contents, [
        (rrb.TimeSeriesView, "/runs", "return per policy (first episode of each)", [f"+ {r}/scalars/return" for r in runs]),
        (rrb.TimeSeriesView, "/runs", "speed per policy (first episode of each)", [f"+ {r}/scalars/speed" for r in runs]),
        (rrb.StateTimelineView, "/runs", "action per policy (first episode of each)", [f"+ {r}/action" for r in runs]),
    ], runs=runs)
    return rrb.Vertical(*views, name="compare policies") if views else None


def recording_blueprint(contents: RecordingContents) -> rrb.Blueprint:
    """The 3D track, per-policy comparison, per-run time series, events, results."""
    labels = list(contents.runs)
    first = {l: eps[0] for l, eps in contents.runs.items() if eps}
    labels = [l for l in labels if l in first]
    track = rrb.Spatial3DView(origin="/", contents=["+ /track/**", "+ /runs/**"], name="track",
                              eye_controls=eye_for_track(contents.track_centre, contents.track_size))
    episodes = [run_path(l, e) for l in labels for e in contents.runs[l]]
    weights = sorted(p for p in contents.logged if p.startswith("/results/weights/"))
    heat_maps = sorted(p for p in contents.logged if p.startswith("/results/value/"))
    below = _views(contents, [
        (rrb.TextDocumentView, "/results", "results", ["+ /results/table"]),
        (rrb.BarChartView, "/results", "learned weights", [f"+ {p}" for p in weights]),
        (rrb.TextLogView, "/runs", "events", [f"+ {p}/events" for p in episodes]),
        (rrb.TextLogView, "/runs", "table look-ups", [f"+ {p}/lookup" for p in episodes]),
    ])
    for p in heat_maps:
        below.append(rrb.Spatial3DView(origin="/", contents=["+ /track/walls", "+ /track/finish", f"+ {p}"],
                                       name=f"{p.rsplit('/', 1)[-1]}: value map",
                                       eye_controls=eye_for_track(contents.track_centre, contents.track_size)))
    left = rrb.Vertical(track, rrb.Tabs(*below, name="results / events"), row_shares=[1, 1]) if below else track
    tabs = ([_compare_views(contents, labels, first)] if len(labels) > 1 else []) + \
        [_per_run_views(contents, l, first[l]) for l in labels]
    tabs = [t for t in tabs if t is not None]
    right = rrb.Tabs(*tabs, name="time series") if tabs else None
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]) if right is not None else left,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline="sim_time", play_state="paused"),
    )


def view_queries(blueprint: rrb.Blueprint) -> list[tuple[str, str, list[str]]]:
    """``(view name, class, content expressions)`` of every view in ``blueprint``."""
    out: list[tuple[str, str, list[str]]] = []

    def walk(part) -> None:
        if isinstance(part, rrb.View):
            exprs = [part.contents] if isinstance(part.contents, str) else list(part.contents)
            out.append((str(part.name), type(part).__name__, [str(e).replace("$origin", str(part.origin)) for e in exprs]))
        for child in getattr(part, "contents", []) if isinstance(part, rrb.Container) else []:
            walk(child)

    root = blueprint.root_container
    walk(root)
    return out


def matches(expression: str, entity: str) -> bool:
    """Whether one ``+ path`` or ``+ path/**`` filter expression includes ``entity``."""
    rule = expression.strip()
    if rule.startswith("+"):
        rule = rule[1:].strip()
    if rule.endswith("/**"):
        prefix = rule[:-3].rstrip("/")
        return entity == prefix or entity.startswith(prefix + "/") or prefix == ""
    if "*" in rule:
        return False  # Rerun supports no other wildcard
    return entity == rule
