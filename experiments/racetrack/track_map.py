"""Drawing a racetrack map and a trajectory on it (``apprentice track show``, Fig. 4)."""

from __future__ import annotations

import io

import numpy as np

from learning.domains.racetrack import FINISH, OFF_ROAD, RacetrackDomain


def describe(domain: RacetrackDomain) -> str:
    """The map as text (top row first) with its sizes and legend."""
    track, st = domain.track, domain.states
    lines = [
        f"{track.name}: {track.width} x {track.height} cells, {st.n_cells} road cells "
        f"({len(track.start_cells)} start, {len(track.finish_cells)} finish), "
        f"{st.n_cells} x 25 velocities = {st.n_states} states, 5 actions",
        "legend: '.' road  '#' off-road  'S' start  'F' finish  (x right, y up)",
        "",
        str(track),
    ]
    return "\n".join(lines)


def race_once(domain: RacetrackDomain, policy: np.ndarray, *, seed: int = 0, max_steps: int = 200, start=None):
    """One seeded run from the start distribution (or state ``start``) until the first finish.

    Returns a list of ``(state, action, event)`` steps (event in ON_ROAD, OFF_ROAD, FINISH).
    """
    mdp, dyn = domain.mdp, domain.dynamics
    pi = mdp.check_policy(policy)
    rng = np.random.default_rng(seed)
    s = int(rng.choice(mdp.n_states, p=mdp.initial)) if start is None else int(start)
    off_sum = np.asarray(dyn.off_road.sum(axis=1)).ravel()
    steps = []
    for _ in range(max_steps):
        a = int(rng.choice(mdp.n_actions, p=pi[s]))
        r = s * mdp.n_actions + a
        u = rng.random()
        if u < dyn.finish[r]:
            steps.append((s, a, FINISH))
            break
        m = dyn.off_road if u < dyn.finish[r] + off_sum[r] else dyn.on_road
        event = OFF_ROAD if m is dyn.off_road else 0
        lo, hi = m.indptr[r], m.indptr[r + 1]
        p = m.data[lo:hi] / m.data[lo:hi].sum()
        steps.append((s, a, event))
        s = int(m.indices[lo + rng.choice(hi - lo, p=p)])
    return steps


def draw_png(domain: RacetrackDomain, steps=None, *, title: str | None = None) -> bytes:
    """A PNG of the map, with a trajectory's positions (and its off-road steps) if given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    track, st = domain.track, domain.states
    code = np.zeros((track.height, track.width))
    code[track.road] = 1
    for x, y in track.start_cells:
        code[y, x] = 2
    for x, y in track.finish_cells:
        code[y, x] = 3
    fig, ax = plt.subplots(figsize=(track.width / 3 + 1, track.height / 3 + 1))
    ax.imshow(code, origin="lower", cmap=ListedColormap(["#444444", "#e8e8e8", "#7fc97f", "#f0a0a0"]),
              vmin=0, vmax=3, interpolation="nearest")
    ax.set_xticks(np.arange(-0.5, track.width, 1), minor=True)
    ax.set_yticks(np.arange(-0.5, track.height, 1), minor=True)
    ax.grid(which="minor", color="#bbbbbb", linewidth=0.3)
    ax.tick_params(which="minor", length=0)
    if steps:
        xy = np.array([st.cell_of(s) for s, _, _ in steps], dtype=float)
        last_s, last_a, last_event = steps[-1]
        if last_event == FINISH:
            # draw the finishing move up to the line: position + velocity after the action
            x, y = st.cell_of(last_s)
            vx, vy = st.velocity_of(last_s)
            vx += {1: 1, 2: -1}.get(last_a, 0)
            vy += {3: 1, 4: -1}.get(last_a, 0)
            xy = np.vstack([xy, [x + np.clip(vx, -2, 2), y + np.clip(vy, -2, 2)]])
        ax.plot(xy[:, 0], xy[:, 1], "-o", color="#1f4e9e", markersize=3, linewidth=1.2, label="expert")
        off = [st.cell_of(s) for s, _, e in steps if e == OFF_ROAD]
        if off:
            off = np.array(off)
            ax.plot(off[:, 0], off[:, 1], "x", color="#d62728", markersize=8, mew=2, label="off-road step")
        ax.legend(loc="upper right", fontsize=7)
    ax.set_title(title or track.name, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()
