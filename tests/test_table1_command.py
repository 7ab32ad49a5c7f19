"""``apprentice reproduce table1 --quick``: the Table 1/3 pipeline end to end on 8x8 grids."""

from __future__ import annotations

from experiments.cli import main
from experiments.gridworld.table1_report import read_records
from experiments.gridworld.table1_run import METHODS


def test_table1_quick_writes_both_tables_and_resumes(tmp_path):
    assert main(["reproduce", "table1", "--quick", "--seeds", "1", "--output-dir", str(tmp_path)]) == 0
    records = read_records(tmp_path / "table1.csv")
    assert len(records) == 2 * len(METHODS)  # 2 rows x 1 draw x every column
    by_method = {r["method"]: r for r in records if r["regions"] == 4}
    assert set(by_method) == set(METHODS)
    expert = by_method["expert"]["exact"]
    assert expert > 0
    assert by_method["complete policy"]["exact"] >= 0.98 * expert
    table1 = (tmp_path / "table1.md").read_text()
    assert "| 8x8 | 4 | 20 |" in table1 and "Where ours differ" in table1
    assert "soft hom." in (tmp_path / "table3.md").read_text()
    # Resuming runs nothing new; --report-only rewrites from the CSV with the notes.
    assert main(["reproduce", "table1", "--quick", "--seeds", "1", "--resume", "--output-dir", str(tmp_path)]) == 0
    assert len(read_records(tmp_path / "table1.csv")) == len(records)
    assert main(["reproduce", "table1", "--report-only", "--note", "provenance", "--output-dir", str(tmp_path)]) == 0
    assert "- provenance" in (tmp_path / "table3.md").read_text()


def test_table1_rejects_bad_options(tmp_path):
    assert main(["reproduce", "table1", "--quick", "--sizes", "7", "--output-dir", str(tmp_path)]) == 2
    assert main(["reproduce", "table1", "--quick", "--jobs", "0", "--output-dir", str(tmp_path)]) == 2
    assert main(["reproduce", "table1", "--report-only", "--output-dir", str(tmp_path / "empty")]) == 2
