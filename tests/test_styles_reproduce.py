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
    printed = capsys.readouterr()
    assert code == 0, printed
    rows = _rows(out)
    assert len(rows) == 2 * 2 * 2 * 2  # settings x styles x n x methods
    # off a terminal the progress is plain lines, the last one at the whole run
    progress = [line for line in printed.out.splitlines() if line.startswith("styles runs:")]
    assert progress and progress[-1].startswith("styles runs: 16/16 (100 %)")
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


def _rows(out) -> list[dict]:
    return list(csv.DictReader(line for line in (out / "styles.csv").read_text().splitlines()
                               if not line.startswith("#")))


def test_worker_processes_give_the_same_runs_and_report_each(tmp_path, capsys):
    """--jobs 2 (one style per process, their runs reported through a queue) = --jobs 1."""
    args = ["reproduce", "styles", "--track", "tiny", "--settings", "racetrack", "--seeds", "2", "--n", "1",
            "--methods", "mmp", "lpal", "--styles", "cautious", "racer"]
    assert main([*args, "--out", str(tmp_path / "one")]) == 0
    capsys.readouterr()
    assert main([*args, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    progress = [line for line in capsys.readouterr().out.splitlines() if line.startswith("styles runs:")]
    assert progress[-1].startswith("styles runs: 8/8 (100 %)")
    science = ("setting", "style", "method", "n", "seed", "ratio", "value", "feature_distance", "fit_p_value")
    one, two = _rows(tmp_path / "one"), _rows(tmp_path / "two")
    assert len(one) == 8
    assert [[r[k] for k in science] for r in one] == [[r[k] for k in science] for r in two]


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
    # the MaxEnt pair gets its own line, judged by the same threshold, after the MMP pair's
    rows += [row(s, m, r, 0) for s, m, r in (("a", "bootstrapped-maxent-irl", 0.96), ("b", "bootstrapped-maxent-irl", 0.95),
                                             ("a", "maxent-irl", 0.4), ("b", "maxent-irl", 0.6))]
    lines = claims(rows, refs)
    assert "bootstrapped MMP / demonstrator" in lines[0] and "not met" in lines[0]
    assert lines[1].startswith("* mujoco, n = 1, bootstrapped MaxEnt IRL / demonstrator over 1 seed(s)")
    assert "a 0.960 (MaxEnt IRL 0.400); b 0.950 (MaxEnt IRL 0.600)" in lines[1]
    assert "threshold (set on bootstrapped MMP) >= 0.95 in every style: met" in lines[1]
    assert "beats Monte Carlo in every style: yes" in lines[1]
    assert sum("learning took" in line for line in lines) == 4


def test_partial_outputs_say_so_and_leave_the_missing_panel_empty(tmp_path):
    from experiments.styles.reproduce import write_outputs

    def row(setting, style):
        return {"setting": setting, "style": style, "method": "mmp", "n": 1, "seed": 0, "ratio": 0.9, "value": 9.0,
                "demonstrator_value": 10.0, "feature_distance": 1.0, "learn_seconds": 2.0, "learn_cpu_seconds": 1.0,
                "finish_rate": 1.0, "trust_warnings": 0, "race_warnings": 0, "trust_reasons": ""}

    done = [("racetrack", "cautious"), ("racetrack", "racer"), ("mujoco", "cautious")]  # (mujoco, racer) not yet
    refs = [{"setting": s, "style": t, "demonstrator_value": 10.0, "paper_expert_ratio": 0.8} for s, t in done]
    write_outputs(tmp_path, [row(s, t) for s, t in done], refs, "apprentice reproduce styles",
                  note="Partial: 3 of 4 (setting, style) tasks done.")
    md = (tmp_path / "styles.md").read_text()
    assert "Partial: 3 of 4 (setting, style) tasks done._" in md and "## mujoco, style racer" not in md
    assert (tmp_path / "styles.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "styles.csv").read_text().startswith("# Generated by")


def test_paired_section_differences_by_seed_and_reads_back_from_the_csv(tmp_path):
    from experiments.styles.paired_report import main as report
    from experiments.styles.reproduce import FIELDS, paired_section
    from experiments.output import csv_text

    def row(method, seed, ratio):
        return {"setting": "racetrack", "style": "racer", "method": method, "n": 1, "seed": seed, "ratio": ratio,
                "value": 1.0, "demonstrator_value": 1.0, "feature_distance": 0.0, "learn_seconds": 1.0,
                "learn_cpu_seconds": 1.0, "finish_rate": float("nan"), "fit_p_value": float("nan"), "trust_warnings": 0, "race_warnings": 0,
                "trust_reasons": ""}

    rows = [row("bootstrapped-mmp", s, r) for s, r in enumerate((0.9, 0.95, 1.0))]
    rows += [row("mmp", s, r) for s, r in enumerate((0.8, 0.8, 0.8))]
    text = "\n".join(paired_section(rows))
    # differences +0.1, +0.15, +0.2: mean 0.15, half-width t(0.975, 2) * 0.05 / sqrt(3) = 0.124
    assert "| racetrack | racer | 1 | +0.100, +0.150, +0.200 | +0.150 [+0.026, +0.274] | yes |" in text
    assert paired_section([r for r in rows if r["method"] == "mmp"]) == []  # nothing to pair
    assert "MaxEnt" not in text  # only the pairs the rows hold
    # the MaxEnt pairs, from rows that another invocation wrote: boot MaxEnt 1.0 on every seed
    maxent = [row("bootstrapped-maxent-irl", s, 1.0) for s in range(3)] + [row("maxent-irl", s, 0.5) for s in range(3)]
    text = "\n".join(paired_section(rows + maxent))
    assert "## Bootstrapped MMP minus" not in text and "## Bootstrapped minus Monte Carlo MMP, paired by seed" in text
    assert "## Bootstrapped MaxEnt IRL minus MaxEnt IRL, paired by seed" in text
    assert "| racetrack | racer | 1 | +0.500, +0.500, +0.500 | +0.500 [+0.500, +0.500] | yes |" in text
    # boot MaxEnt minus boot MMP: +0.1, +0.05, 0.0
    assert "## Bootstrapped MaxEnt IRL minus bootstrapped MMP, paired by seed" in text
    assert "| racetrack | racer | 1 | +0.100, +0.050, +0.000 | +0.050 [-0.074, +0.174] | no |" in text
    path = tmp_path / "styles.csv"
    path.write_text(csv_text(rows, FIELDS, header="Generated by a test"))
    assert report([str(path)]) == 0
    assert report([str(tmp_path / "missing.csv")]) == 2
    assert report([str(path), "--pair", "bootstrapped-mmp", "no-such-learner"]) == 2


def test_figure_draws_lpal_on_a_generaliser_dashed_in_the_generalisers_colour():
    from experiments.styles.reproduce import _line_looks

    looks = _line_looks(["bootstrapped-mmp", "mmp", "knn", "lpal+knn", "regression", "lpal+regression"])
    assert looks["lpal+knn"]["color"] == looks["knn"]["color"] and looks["lpal+knn"]["ls"] == "--"
    assert looks["lpal+regression"]["color"] == looks["regression"]["color"]
    assert looks["knn"]["ls"] == "-" and looks["bootstrapped-mmp"]["marker"] == "o"
    plain = ["bootstrapped-mmp", "mmp", "knn", "regression"]
    assert len({looks[m]["color"] for m in plain}) == len(plain)  # one colour per family
    # the first methods keep matplotlib's default cycle (tab10), as the committed figures have them
    import matplotlib
    assert looks["bootstrapped-mmp"]["color"] == matplotlib.colormaps["tab10"].colors[0]
    many = ["bootstrapped-mmp", "mmp", "lpal", "bootstrapped-lpal", "maxent-irl", "bootstrapped-maxent-irl", "knn",
            "knn-euclidean", "soft-local-homomorphism", "maximum-entropy", "regression", "complete-policy"]
    looks = _line_looks(many)
    assert len({looks[m]["color"] for m in many}) == len(many)  # tab20 beyond ten families


def test_one_style_figure_is_wide_enough_for_its_legend_and_grows_with_its_rows():
    import io

    import matplotlib.image

    from experiments.styles.reproduce import _figure

    def row(method, n):
        return {"setting": "mujoco", "style": "cautious", "method": method, "n": n, "seed": 0, "ratio": 0.5,
                "value": 1.0, "demonstrator_value": 2.0, "feature_distance": 1.0, "learn_seconds": 1.0,
                "learn_cpu_seconds": 1.0, "finish_rate": 1.0, "fit_p_value": float("nan"), "trust_warnings": 0,
                "race_warnings": 0, "trust_reasons": ""}

    refs = [{"setting": "mujoco", "style": "cautious", "paper_expert_ratio": 0.6}]
    few = matplotlib.image.imread(io.BytesIO(_figure([row("mmp", 1)], refs)))
    many_methods = ["lpal", "bootstrapped-lpal", "knn", "lpal+knn", "knn-euclidean", "lpal+knn-euclidean",
                    "soft-local-homomorphism", "maximum-entropy", "regression", "complete-policy"]
    many = matplotlib.image.imread(io.BytesIO(_figure([row(m, 1) for m in many_methods], refs)))
    assert few.shape[1] == many.shape[1] == round(5.6 * 110)  # 5.6 inches at the figure's 110 dpi
    assert many.shape[0] > few.shape[0]  # 12 legend entries in 2 columns: 6 rows, 4 more than 2


def test_a_rerun_resumes_from_the_finished_seeds_with_the_same_rows(tmp_path, capsys):
    """Each finished seed is kept in OUT/.styles-runs/; a rerun takes it from there, a damaged one
    is run again, other options do not reuse it, and the rows are those of a fresh run."""
    args = ["reproduce", "styles", "--track", "tiny", "--settings", "racetrack", "--n", "1", "2",
            "--methods", "mmp", "--styles", "racer"]
    out = tmp_path / "resumed"
    assert main([*args, "--seeds", "1", "--out", str(out)]) == 0
    kept = sorted((out / ".styles-runs").glob("*.json"))
    assert [p.name.split("-")[:3] for p in kept] == [["racetrack", "racer", "seed0"]]
    capsys.readouterr()
    assert main([*args, "--seeds", "3", "--out", str(out)]) == 0
    assert "resuming: 2 runs of earlier attempts" in capsys.readouterr().out
    assert "2 of the 6 runs were kept from an earlier attempt" in (out / "styles.md").read_text()
    assert len(list((out / ".styles-runs").glob("*.json"))) == 3
    (out / ".styles-runs" / kept[0].name).write_text("{not json")
    assert main([*args, "--seeds", "3", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "unreadable finished seed" in printed.err and "resuming: 4 runs" in printed.out
    assert main([*args, "--seeds", "3", "--no-resume", "--out", str(tmp_path / "fresh")]) == 0
    assert "kept from an earlier attempt" not in (tmp_path / "fresh" / "styles.md").read_text()
    assert not (tmp_path / "fresh" / ".styles-runs").exists()
    science = ("method", "n", "seed", "ratio", "value", "feature_distance", "fit_p_value", "trust_warnings")
    assert [[r[k] for k in science] for r in _rows(out)] == [[r[k] for k in science] for r in _rows(tmp_path / "fresh")]
    assert "policy fit test flags the demonstrator's own policy in" in (out / "styles.md").read_text()
    capsys.readouterr()
    assert main([*args, "--seeds", "3", "--demo-length", "7", "--out", str(out)]) == 0  # other options: run again
    assert "resuming" not in capsys.readouterr().out
