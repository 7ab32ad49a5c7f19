"""``apprentice reproduce styles`` end to end at a tiny size (both settings)."""

import csv

import numpy as np

from experiments.cli import main


def test_reproduce_styles_tiny(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("APPRENTICE_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "results"
    code = main(["reproduce", "styles", "--track", "tiny", "--seeds", "1", "--n", "1", "2", "--episodes", "2",
                 "--samples", "3", "--methods", "mmp", "bootstrapped-mmp", "--styles", "cautious", "racer",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr()
    rows = list(csv.DictReader(line for line in (out / "styles.csv").read_text().splitlines()
                               if not line.startswith("#")))
    assert len(rows) == 2 * 2 * 2 * 2  # settings x styles x n x methods
    assert {r["setting"] for r in rows} == {"racetrack", "mujoco"}
    assert all(np.isfinite(float(r["ratio"])) for r in rows)
    # exact racetrack ratios never exceed the demonstrator's optimum
    assert all(float(r["ratio"]) <= 1 + 1e-9 for r in rows if r["setting"] == "racetrack")
    md = (out / "styles.md").read_text()
    assert "apprentice" in md and "## mujoco, style racer" in md and "paper's expert" in md
    assert (out / "styles.png").read_bytes()[:4] == b"\x89PNG"
    # the last rewrite is the whole run: no partial note; CPU seconds beside the wall seconds
    assert "Partial" not in md and "learn s (wall / CPU)" in md
    assert all(float(r["learn_cpu_seconds"]) > 0 for r in rows)


def test_reproduce_styles_refuses_unknown_names(capsys):
    assert main(["reproduce", "styles", "--styles", "nascar"]) == 2
    assert "unknown style" in capsys.readouterr().err
    assert main(["reproduce", "styles", "--methods", "best-guess"]) == 2


def test_claims_check_the_target_on_the_numbers():
    from experiments.styles.reproduce import claims

    def row(style, method, ratio, seed):
        out = {"setting": "mujoco", "style": style, "method": method, "n": 1, "seed": seed, "ratio": ratio,
               "feature_distance": 0.0, "learn_seconds": 1.0}
        if method == "bootstrapped-mmp":
            out["learn_cpu_seconds"] = 2.0
        return out

    refs = [{"setting": "mujoco", "style": "a"}, {"setting": "mujoco", "style": "b"}]
    rows = [row("a", "bootstrapped-mmp", 0.97, 0), row("a", "bootstrapped-mmp", 0.95, 1), row("a", "mmp", 0.5, 0),
            row("b", "bootstrapped-mmp", 0.99, 0), row("b", "mmp", 0.999, 0)]
    line, boot_time, mc_time = claims(rows, refs)
    assert "a 0.960 (Monte Carlo MMP 0.500)" in line and "every style: met" in line
    assert "beats Monte Carlo in every style: no" in line
    assert "learning took 1.0 s wall (max 1.0), 2.0 s CPU" in boot_time and "target < 10 s per run: met" in boot_time
    assert "nan s CPU" in mc_time and "not met" in mc_time  # no CPU figure: the target cannot be called met
    rows[0]["ratio"] = 0.90
    assert "not met" in claims(rows, refs)[0]
