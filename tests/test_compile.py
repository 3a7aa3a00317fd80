"""`Agent(compile=...)`: torch.compile in place, so the state dict and checkpoints are the same with and without it,
and the compiled D network computes what the eager one does (tiny sizes, CPU inductor: its forward and backward
compile in ~50 s on 2 cores with an empty inductor cache, ~8 s from the cache)."""

from __future__ import annotations

import lightning as L
import pytest
import torch

from jedi.agent.agent import Agent
from jedi.agent.compilation import DEFAULT
from jedi.models.dynamics import PixelDiffusion
from tests.helpers import DEBUG, ROOT
from tests.models.tiny import FRAME, agent_pair, tiny_dynamics

TOLERANCE = {"atol": 1e-5, "rtol": 1e-4}


def network_inputs() -> tuple[torch.Tensor, ...]:
    """D's network's inputs at batch 4: a noisy latent, its noise levels, 4 conditioning latents and actions."""
    g = torch.Generator().manual_seed(1)
    return (torch.randn(4, 4, 8, 8, generator=g), torch.rand(4, generator=g) + 0.3,
            torch.randn(4, 4, 4, 8, 8, generator=g), torch.randint(0, 3, (4, 4), generator=g))


def is_compiled(module: torch.nn.Module) -> bool:
    """Whether `module.compile()` was called on it (nn.Module keeps the compiled call in `_compiled_call_impl`)."""
    return module._compiled_call_impl is not None


def test_true_compiles_d_e_and_r_and_a_list_the_networks_it_names():
    _, default = agent_pair(compile=True)
    assert default.compiled == DEFAULT == ("denoiser", "encoder", "reward_end")
    assert all(is_compiled(m) for m in (default.world_model.dynamics.denoiser, default.world_model.dynamics.encoder,
                                        default.world_model.reward_end))
    assert not is_compiled(default.actor_critic.net)
    _, listed = agent_pair(compile=["encoder", "reward_end", "actor_critic"])
    assert listed.compiled == ("encoder", "reward_end", "actor_critic")
    assert not is_compiled(listed.world_model.dynamics.denoiser)
    assert all(is_compiled(m) for m in (listed.world_model.dynamics.encoder, listed.world_model.reward_end,
                                        listed.actor_critic.net))
    assert agent_pair(compile=False)[1].compiled == ()


def test_a_component_the_plugin_lacks_or_does_not_know_is_refused():
    pixel = PixelDiffusion(3, channels=(8,), depths=(1,), attention=(False,), cond_dim=16, frame_size=FRAME)
    assert Agent(num_actions=3, dynamics=pixel, compile=True).compiled == ("denoiser", "reward_end")  # no encoder
    with pytest.raises(ValueError, match="model.compile: the dynamics plugin has no encoder network to compile"):
        Agent(num_actions=3, dynamics=pixel, compile=["encoder"])
    with pytest.raises(ValueError, match="unknown component 'unet'; choose from denoiser, encoder"):
        Agent(num_actions=3, dynamics=tiny_dynamics(), compile=["unet"])


def test_the_state_dict_keys_do_not_change():
    eager, compiled = agent_pair(compile=["denoiser", "encoder", "reward_end", "actor_critic"])
    assert list(compiled.state_dict()) == list(eager.state_dict())
    assert not any("_orig_mod" in key for key in compiled.state_dict())


@pytest.mark.parametrize("written_with", [True, False], ids=["compiled", "eager"])
def test_a_checkpoint_loads_with_compile_on_and_off(tmp_path, written_with):
    writer = agent_pair(compile=written_with)[1]
    path = tmp_path / "last.ckpt"  # what Lightning's checkpoint holds for load_from_checkpoint
    torch.save({"state_dict": writer.state_dict(), "hyper_parameters": dict(writer.hparams),
                "pytorch-lightning_version": L.__version__}, path)
    for compile in (True, False):
        loaded = Agent.load_from_checkpoint(path, weights_only=True, compile=compile)  # strict
        assert loaded.compiled == (DEFAULT if compile else ())
        assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), writer.state_dict().values(), strict=True))


@pytest.mark.integration  # the CPU inductor's compile of a forward and backward takes most of a minute
def test_the_compiled_d_network_computes_what_eager_does_and_its_trained_weights_load_into_eager():
    eager, compiled = agent_pair(compile=True)
    graphs = torch._dynamo.utils.counters["stats"]["unique_graphs"]
    inputs = network_inputs()
    out_eager = eager.world_model.dynamics.network(*inputs)  # (4, 4, 8, 8)
    out_compiled = compiled.world_model.dynamics.network(*inputs)
    assert torch._dynamo.utils.counters["stats"]["unique_graphs"] > graphs  # inductor compiled a graph, not a fallback
    torch.testing.assert_close(out_compiled, out_eager, **TOLERANCE)
    out_eager.square().mean().backward()
    out_compiled.square().mean().backward()
    grads = [(a.grad, b.grad) for a, b in zip(eager.parameters(), compiled.parameters(), strict=True) if a.grad is not None]
    assert len(grads) == len(list(eager.world_model.dynamics.denoiser.parameters()))
    for grad_eager, grad_compiled in grads:
        torch.testing.assert_close(grad_compiled, grad_eager, **TOLERANCE)
    torch.optim.SGD(compiled.parameters(), lr=0.1).step()  # weights no eager agent has had
    fresh = Agent(num_actions=3, dynamics=tiny_dynamics())
    fresh.load_state_dict(compiled.state_dict())
    torch.testing.assert_close(compiled.world_model.dynamics.network(*inputs), fresh.world_model.dynamics.network(*inputs),
                               **TOLERANCE)


def test_jedi_fit_refuses_a_network_the_plugin_lacks_in_one_line_and_writes_nothing(tmp_path, jedi_main):
    run = tmp_path / "run"
    done = jedi_main("fit", "--config", str(DEBUG), "--config", str(ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"),
                     "--model.compile", "[encoder]", "--trainer.default_root_dir", str(run))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == ["jedi fit: error: model.compile: the dynamics plugin has no encoder network "
                                                "to compile"]  # that line only
    assert not run.exists() or sorted(p.name for p in run.iterdir()) in ([], [".lock"])
