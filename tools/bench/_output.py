"""Shared output of the benchmark scripts: one JSON object, or a two-column table of measurements."""

from __future__ import annotations

import json


def print_measurements(results: dict[str, float | int], as_json: bool) -> None:
    """Print `results` as indented JSON, or as a readable `measurement  value` table."""
    if as_json:
        print(json.dumps(results, indent=2))
        return
    width = max(len(k) for k in results) + 2
    print(f"{'measurement':<{width}} {'value':>10}")
    for key, value in results.items():
        print(f"{key:<{width}} {value:>10.3f}" if isinstance(value, float) else f"{key:<{width}} {value:>10}")
