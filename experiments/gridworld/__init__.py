"""Section 7.1-7.2 on the gridworld: Tables 1, 2 and 3 (runs, records, reports)."""
