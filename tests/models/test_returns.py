"""λ-returns against hand-computed examples."""

import pytest
import torch

from jedi.models.returns import lambda_returns

R = torch.tensor([[1.0, 0.0, 2.0]])
V_NEXT = torch.tensor([[4.0, 8.0, 16.0]])  # V(s_1), V(s_2), V(s_3)
NONE = torch.zeros(1, 3)


def at(t: int) -> torch.Tensor:
    flags = torch.zeros(1, 3)
    flags[0, t] = 1
    return flags


def test_no_ends():
    # G2 = 2 + .5*16 = 10; G1 = 0 + .5*(.5*8 + .5*10) = 4.5; G0 = 1 + .5*(.5*4 + .5*4.5) = 3.125
    g = lambda_returns(R, NONE, NONE, V_NEXT, gamma=0.5, lam=0.5)
    torch.testing.assert_close(g, torch.tensor([[3.125, 4.5, 10.0]]))


def test_termination_stops_bootstrapping():
    # G1 = 0 (terminal: no value after it); G0 = 1 + .5*(.5*4 + .5*0) = 2
    g = lambda_returns(R, at(1), NONE, V_NEXT, gamma=0.5, lam=0.5)
    assert g[0, :2].tolist() == [2.0, 0.0]


def test_truncation_bootstraps_fully_and_does_not_look_past_it():
    # G1 = 0 + .5*8 = 4; G0 = 1 + .5*(.5*4 + .5*4) = 3
    g = lambda_returns(R, NONE, at(1), V_NEXT, gamma=0.5, lam=0.5)
    assert g[0, :2].tolist() == [3.0, 4.0]


def test_lambda_zero_is_one_step_td_and_lambda_one_is_monte_carlo():
    td = lambda_returns(R, at(2), NONE, V_NEXT, gamma=0.5, lam=0.0)
    torch.testing.assert_close(td, torch.tensor([[1 + 0.5 * 4, 0 + 0.5 * 8, 2.0]]))
    mc = lambda_returns(R, NONE, NONE, V_NEXT, gamma=0.5, lam=1.0)
    torch.testing.assert_close(mc, torch.tensor([[1 + 0.5 * (0 + 0.5 * (2 + 0.5 * 16)), 0 + 0.5 * (2 + 0.5 * 16), 10.0]]))


def test_batch_rows_are_independent_and_shapes_are_checked():
    g = lambda_returns(torch.cat([R, R]), torch.cat([NONE, at(1)]), torch.cat([NONE, NONE]), torch.cat([V_NEXT, V_NEXT]),
                       gamma=0.5, lam=0.5)
    assert g[0].tolist() == [3.125, 4.5, 10.0] and g[1, :2].tolist() == [2.0, 0.0]
    with pytest.raises(ValueError, match=r"\(B, H\)"):
        lambda_returns(R[0], NONE[0], NONE[0], V_NEXT[0])
