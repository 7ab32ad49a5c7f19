"""Where reproductions write: a smoke run (--quick) never touches the committed results/."""

from pathlib import Path

import pytest

from experiments.cli import main
from experiments.output import output_dir


def test_output_dir_defaults():
    assert output_dir(None, quick=False, name="fig5") == Path("results")
    assert output_dir(None, quick=True, name="fig5") == Path("runs/fig5-quick")
    assert output_dir("elsewhere", quick=True, name="fig5") == Path("elsewhere")
    with pytest.raises(ValueError, match="smoke run"):
        output_dir("results", quick=True, name="fig5")


@pytest.mark.parametrize("argv", [
    ["reproduce", "fig5", "--quick", "--out", "results"],
    ["reproduce", "fig7", "--quick", "--out", "results"],
    ["reproduce", "mujoco", "--quick", "--out", "results"],
    ["reproduce", "table1", "--quick", "--output-dir", "results"],
    ["reproduce", "table2", "--quick", "--output-dir", "results"],
])
def test_quick_runs_refuse_results_before_any_work(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert "smoke run" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


def test_figure_bands_stay_in_the_possible_range():
    import numpy as np

    from experiments.mujoco.figure import band

    lo, hi = band(np.array([0.9, 0.1]), np.array([0.3, 0.3]), "finish_rate")
    np.testing.assert_allclose(lo, [0.6, 0.0])
    np.testing.assert_allclose(hi, [1.0, 0.4])
    lo, _ = band(np.array([10.0]), np.array([25.0]), "steps_to_finish")
    assert lo[0] == 0.0


def test_a_diagnostic_report_is_written_even_when_its_reader_goes_away(tmp_path, monkeypatch):
    import sys

    from experiments.output import diagnostic_report

    class GoneReader:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", GoneReader())
    out = tmp_path / "report.md"
    diagnostic_report("experiments.x", "A title", "First line.\n\nWhat it is.", "| a |\n|---|\n| 1 |", ["--y"], str(out))
    text = out.read_text()
    assert text.startswith("# A title\n") and "`python -m experiments.x --y`" in text and text.endswith("| 1 |\n")
