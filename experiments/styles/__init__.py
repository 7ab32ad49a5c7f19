"""Driving styles in the experiments: style demonstrators, their scores, ``reproduce styles``."""
