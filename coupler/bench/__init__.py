"""Benchmarks: each prints a table and can write its results as JSON."""

from __future__ import annotations

import json as _json
from pathlib import Path as _Path


def write_json(json_path: str | None, data: dict) -> None:
    """Write a benchmark's results to ``json_path`` (if given) and say so."""
    if not json_path:
        return
    _Path(json_path).parent.mkdir(parents=True, exist_ok=True)
    _Path(json_path).write_text(_json.dumps(data, indent=1))
    print(f"\nwrote {json_path}")
