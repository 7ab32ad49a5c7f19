"""Driving styles: named demonstrators whose reward is a weight vector on the rich basis.

A style is a data file ``learning/domains/styles/<name>.json``::

    {"name": ..., "description": ..., "weights": {"<feature name>": weight, ...}}

with feature names of :func:`learning.domains.racetrack_features.rich_feature_names`
(features not named weigh 0). The weights are the hidden truth the learners must recover:
only the experiments read them, to plan the demonstrator and to score what was learned.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .racetrack_features import rich_feature_names

STYLE_DIR = "styles"


@dataclass(frozen=True)
class Style:
    """A named demonstrator: ``weights`` by rich feature name (the rest weigh 0)."""

    name: str
    description: str
    weights: dict[str, float]

    def vector(self, names: tuple[str, ...] | None = None) -> np.ndarray:
        """The weight vector on ``names`` (default: the rich basis, in its column order)."""
        names = rich_feature_names() if names is None else names
        return np.array([self.weights.get(n, 0.0) for n in names], dtype=float)


def style_names() -> list[str]:
    """The shipped styles, sorted."""
    folder = resources.files(__package__).joinpath(STYLE_DIR)
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def parse_style(data: dict, source: str = "<dict>") -> Style:
    """A :class:`Style` from its JSON object; ValueError naming the bad field or feature."""
    if not isinstance(data, dict) or not isinstance(data.get("weights"), dict):
        raise ValueError(f"{source}: a style needs a 'weights' object of feature name -> number")
    known = set(rich_feature_names())
    weights = {}
    for k, v in data["weights"].items():
        if k not in known:
            raise ValueError(f"{source}: unknown feature {k!r}; the rich basis has: {', '.join(rich_feature_names())}")
        if not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"{source}: weight of {k!r} must be a finite number, got {v!r}")
        weights[k] = float(v)
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ValueError(f"{source}: a style needs a non-empty 'name'")
    return Style(name, str(data.get("description", "")), weights)


def load_style(name_or_path: str | Path) -> Style:
    """A shipped style by name, or a style JSON file by path."""
    path = Path(name_or_path)
    if path.suffix == ".json" and path.is_file():
        return parse_style(json.loads(path.read_text()), str(path))
    name = str(name_or_path)
    if name not in style_names():
        raise ValueError(f"unknown style {name!r}; shipped styles: {', '.join(style_names())} (or a .json file)")
    text = resources.files(__package__).joinpath(STYLE_DIR, f"{name}.json").read_text()
    return parse_style(json.loads(text), f"{name}.json")


__all__ = ["Style", "load_style", "parse_style", "style_names"]
