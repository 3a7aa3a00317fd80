"""tools/bench/train_steps.py's ratios: JEDI against the pixel baseline in the same conv layout on both sides, and the
rollout's floor at ROLLOUT_FLOOR times the FLOP ratio of that layout."""

from __future__ import annotations

import pytest

from tools.bench import train_steps


def rollout(seconds: float, flops: float) -> dict:
    return {"imagine_s": seconds, "flops": {"imagine_s": flops}}


def test_jedi_and_pixel_are_compared_in_each_layout_both_ran_in_and_held_to_its_flop_ratio():
    results = {"jedi": rollout(2.0, 10.0), "jedi+channels_last": rollout(3.0, 10.0),
               "pixel_diffusion": rollout(30.0, 200.0), "pixel_diffusion+channels_last": rollout(60.0, 200.0)}
    out = train_steps.ratios(results)
    assert (out["nchw:imagine_speedup"], out["nhwc:imagine_speedup"]) == (15.0, 20.0)
    assert out["nchw:imagine_flop_ratio"] == out["nhwc:imagine_flop_ratio"] == 20.0
    floor, kind = train_steps.target_of("nchw:imagine_speedup", out)
    assert kind == "min" and floor == pytest.approx(train_steps.ROLLOUT_FLOOR * 20.0)
    assert out["nchw:imagine_speedup"] < floor <= out["nhwc:imagine_speedup"]  # NCHW flagged, NHWC not
    assert train_steps.target_of("jedi+channels_last:imagine_speedup", out) is None  # NHWC against NCHW: no bound


def test_a_ratio_across_layouts_is_not_reported():
    out = train_steps.ratios({"jedi+channels_last": rollout(2.0, 10.0), "pixel_diffusion": rollout(30.0, 200.0)})
    assert out == {}
