"""Per-component optimizers: the encoder's 0.3x learning rate, weight-decay exclusions, linear warm-up."""

import pytest
import torch

from jedi.agent.optim import OptimConfig, component_optimizer, linear_warmup, no_decay_ids
from jedi.agent.world_model import WorldModel, WorldModelOptim
from tests.models.tiny import tiny_dynamics


def world_model() -> WorldModel:
    from jedi.agent.world_model import RewardEndConfig

    return WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16), WorldModelOptim())


def groups_of(optimizer: torch.optim.Optimizer, params) -> set[float]:
    ids = {id(p) for p in params}
    return {g["initial_lr"] for g in optimizer.param_groups if any(id(p) in ids for p in g["params"])}  # before warm-up


def test_the_encoder_learns_at_0_3x_the_rate_of_d_and_of_r():
    wm = world_model()
    optims = wm.make_optimizers()
    encoder = list(wm.dynamics.encoder.parameters())
    for phase, component in (("dynamics", wm.dynamics.denoiser), ("reward_end", wm.reward_end)):
        optimizer, _ = optims[phase]
        assert groups_of(optimizer, component.parameters()) == {1e-4}
        assert [round(lr / 1e-4, 12) for lr in groups_of(optimizer, encoder)] == [0.3]
        in_optimizer = {id(p) for g in optimizer.param_groups for p in g["params"]}
        assert in_optimizer == {id(p) for p in [*component.parameters(), *encoder]}  # nothing else, nothing missing


def test_the_encoders_first_adam_step_is_0_3x_the_denoisers():
    torch.manual_seed(0)
    wm = world_model()
    before = {n: p.detach().clone() for n, p in wm.named_parameters()}
    optimizer, _ = component_optimizer(wm, wm.dynamics.denoiser.parameters(), OptimConfig(weight_decay=0.0, warmup_steps=0),
                                       wm.dynamics.encoder_parameters(), 0.3)  # no warm-up: its first update has lr 0
    for p in wm.parameters():
        p.grad = torch.ones_like(p)
    optimizer.step()
    moved = {n: (p.detach() - before[n]).abs().max().item() for n, p in wm.named_parameters()}
    assert moved["dynamics.denoiser.conv_in.weight"] == pytest.approx(1e-4, rel=1e-3)  # Adam's first step = lr
    assert moved["dynamics.encoder.net.0.weight"] == pytest.approx(0.3e-4, rel=1e-3)
    assert moved["reward_end.conv_in.weight"] == 0.0


def test_no_weight_decay_on_biases_norms_and_embeddings():
    wm = world_model()
    skip = no_decay_ids(wm)
    named = dict(wm.named_parameters())
    assert id(named["dynamics.denoiser.conv_in.bias"]) in skip
    assert id(named["dynamics.denoiser.condition.act_emb.weight"]) in skip
    assert id(named["dynamics.denoiser.norm_out.weight"]) in skip
    assert id(named["dynamics.denoiser.conv_in.weight"]) not in skip
    assert id(named["reward_end.lstm.bias_ih_l0"]) in skip and id(named["reward_end.lstm.bias_hh_l0"]) in skip  # "bias" in name
    assert id(named["reward_end.lstm.weight_hh_l0"]) not in skip
    optimizer, _ = wm.make_optimizers()["dynamics"]
    decay = {g["weight_decay"] for g in optimizer.param_groups if any(id(p) == id(named["dynamics.denoiser.conv_in.weight"])
                                                                       for p in g["params"])}
    assert decay == {0.01}


def test_linear_warmup_reaches_the_base_rate_after_its_steps():
    p = torch.nn.Parameter(torch.zeros(1))
    optimizer = torch.optim.AdamW([p], lr=1e-4)
    schedule = linear_warmup(optimizer, 4)
    lrs = []
    for _ in range(6):
        lrs.append(optimizer.param_groups[0]["lr"])
        optimizer.step()
        schedule.step()
    assert lrs == pytest.approx([0.0, 0.25e-4, 0.5e-4, 0.75e-4, 1e-4, 1e-4])  # DIAMOND's get_lr_sched: step / N


def test_paper_defaults_for_each_component():
    optim = WorldModelOptim()
    assert (optim.dynamics.warmup_steps, optim.dynamics.max_grad_norm, optim.dynamics.weight_decay) == (1000, 1.0, 0.01)
    assert (optim.reward_end.warmup_steps, optim.reward_end.max_grad_norm) == (100, 100.0)
    from jedi.agent.actor_critic import ActorCriticConfig

    ac = ActorCriticConfig()
    assert (ac.optim.weight_decay, ac.optim.warmup_steps, ac.optim.max_grad_norm) == (0.0, 100, 100.0)
    assert (ac.horizon, ac.gamma, ac.lam, ac.entropy_weight) == (15, 0.985, 0.95, 0.001)
