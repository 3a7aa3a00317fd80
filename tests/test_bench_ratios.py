"""tools/bench.py's ratios: JEDI against the pixel baseline, also when JEDI ran only as a flagged variant, and the
rollout's floor at ROLLOUT_FLOOR times its FLOP ratio."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import bench  # noqa: E402


@pytest.mark.parametrize("jedi", ["jedi", "jedi+channels_last"])
def test_the_rollout_speedup_is_held_to_its_flop_ratio(jedi):
    results = {jedi: {"imagine_s": 2.0, "flops": {"imagine_s": 10.0}},
               "pixel_diffusion": {"imagine_s": 30.0, "flops": {"imagine_s": 200.0}}}
    out = bench.ratios(results)
    assert out["imagine_speedup"] == 15.0 and out["imagine_flop_ratio"] == 20.0
    floor, kind = bench.target_of("imagine_speedup", out)
    assert kind == "min" and floor == pytest.approx(bench.ROLLOUT_FLOOR * 20.0)
    assert out["imagine_speedup"] < floor  # 15x against a floor of 18x: this run would be flagged
