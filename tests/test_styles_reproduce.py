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


def test_reproduce_styles_refuses_unknown_names(capsys):
    assert main(["reproduce", "styles", "--styles", "nascar"]) == 2
    assert "unknown style" in capsys.readouterr().err
    assert main(["reproduce", "styles", "--methods", "best-guess"]) == 2


def test_claims_check_the_target_on_the_numbers():
    from experiments.styles.reproduce import claims

    def row(style, method, ratio, seed):
        return {"setting": "mujoco", "style": style, "method": method, "n": 1, "seed": seed, "ratio": ratio,
                "feature_distance": 0.0, "learn_seconds": 1.0}

    refs = [{"setting": "mujoco", "style": "a"}, {"setting": "mujoco", "style": "b"}]
    rows = [row("a", "bootstrapped-mmp", 0.97, 0), row("a", "bootstrapped-mmp", 0.95, 1), row("a", "mmp", 0.5, 0),
            row("b", "bootstrapped-mmp", 0.99, 0), row("b", "mmp", 0.999, 0)]
    (line,) = claims(rows, refs)
    assert "a 0.960 (Monte Carlo MMP 0.500)" in line and "every style: met" in line
    assert "beats Monte Carlo in every style: no" in line
    rows[0]["ratio"] = 0.90
    assert "not met" in claims(rows, refs)[0]
