"""The gridworld commands end to end, with tiny settings."""

import csv

from experiments.cli import main


def test_reproduce_table2_quick_writes_tables(tmp_path, capsys):
    assert main(["reproduce", "table2", "--quick", "--seeds", "1", "--output-dir", str(tmp_path)]) == 0
    text = (tmp_path / "table2.md").read_text()
    assert "apprentice reproduce table2" in text and "machine:" in text
    rows = list(csv.DictReader(open(tmp_path / "table2.csv")))
    assert {r["method"] for r in rows} == {"expert", "Euclidean k-NN", "Monte Carlo MMP", "bootstrapped MMP",
                                           "Monte Carlo LPAL", "bootstrapped LPAL"}
    boot = [float(r["exact"]) for r in rows if r["method"] == "bootstrapped MMP"]
    expert = [float(r["exact"]) for r in rows if r["method"] == "expert"]
    assert sum(boot) >= 0.95 * sum(expert)
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temp files
    assert "## Paired differences for the learner comparisons (C5, C6)" in text
    # --report-only rewrites the report from the CSV alone: the same tables, no learner run
    (tmp_path / "table2.md").unlink()
    assert main(["reproduce", "table2", "--quick", "--report-only", "--output-dir", str(tmp_path)]) == 0
    again = (tmp_path / "table2.md").read_text()
    assert again.split("## Ours (exact)")[1] == text.split("## Ours (exact)")[1]


def test_bound_command_prints_table(capsys):
    assert main(["bound", "--domain", "gridworld:8:4", "--horizon", "400", "--epsilon", "5"]) == 0
    out = capsys.readouterr().out
    assert "Theorem 1" in out and "gridworld:8:4" in out


def test_bad_arguments_give_clear_errors(tmp_path, capsys):
    assert main(["bound", "--domain", "gridworld:8"]) == 2
    assert "gridworld:SIZE:REGIONS" in capsys.readouterr().err
    assert main(["reproduce", "table2", "--quick", "--seeds", "0"]) == 2
    assert main(["reproduce", "table2", "--report-only", "--output-dir", str(tmp_path)]) == 2
    assert "--report-only: no runs in" in capsys.readouterr().err


def test_version_and_bound_defaults(capsys):
    import pytest

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0 and capsys.readouterr().out.startswith("apprentice 0.")
    # The defaults pick a horizon whose tail leaves room for epsilon: every feature gets an M.
    assert main(["bound", "--domain", "gridworld:8:4"]) == 0
    out = capsys.readouterr().out
    assert "none (eps <= tail)" not in out and "H = 299" in out
    # A horizon too short for epsilon says what to change.
    assert main(["bound", "--domain", "gridworld:8:4", "--horizon", "50"]) == 0
    assert "Use --horizon 299 or more" in capsys.readouterr().out
