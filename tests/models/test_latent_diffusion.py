"""JEDI's latent diffusion: the stop-gradient target, gradients into E, random switching, the latent range."""

import random

import pytest
import torch

from jedi.models.dynamics import DiffusionConfig
from tests.models.tiny import conditioning_of_each_term, random_batch, randomize_output_layer, tiny_dynamics


def test_the_target_latent_carries_no_gradient_while_the_conditioning_latents_do():
    torch.manual_seed(0)
    d = tiny_dynamics()
    randomize_output_layer(d)
    z_cond = torch.randn(4, 4, 4, 8, 8, requires_grad=True)
    z_target = torch.randn(4, 4, 8, 8, requires_grad=True)
    loss, _ = d.term(z_cond, torch.zeros(4, 4, dtype=torch.long), z_target, torch.ones(4, dtype=torch.bool))
    loss.backward()
    assert z_target.grad is None
    assert z_cond.grad is not None and z_cond.grad.abs().sum() > 0


def test_the_encoder_learns_from_the_loss_only_through_the_conditioning_frames():
    torch.manual_seed(0)
    d = tiny_dynamics(diffusion=DiffusionConfig(random_switch=0.0))
    randomize_output_layer(d)
    batch = random_batch("dynamics", 4, 5)  # 4 conditioning frames + 1 target: one loss term
    pixels = []
    original = d.encoder.forward

    def spy(x):  # E's input pixels as a leaf, to read the gradient each frame receives
        x = x.detach().requires_grad_()
        pixels.append(x)
        return original(x)

    d.encoder.forward = spy
    loss, _ = d.loss(batch)
    loss.backward()
    grad = pixels[0].grad.view(4, 5, 3, 16, 16)  # (B, L, 3, H, W) gradient on E's input frames
    assert grad[:, :4].abs().sum() > 0  # the conditioning frames
    assert grad[:, 4].abs().sum() == 0  # the target frame: stop-gradient
    assert all(p.grad is not None for p in d.encoder.parameters())


def test_d_is_preconditioned_at_the_total_noise_level_when_sampling():
    # a fresh D's F is its output conv's bias (zero-initialised weight), so D(x; sigma) = clamp(c_skip x + c_out b):
    # at the sampler's last level, sigma 0.002, DIAMOND's offset noise makes c_skip 1 / (1 + 0.3^2), not ~1
    d = tiny_dynamics()
    torch.nn.init.zeros_(d.denoiser.conv_out.bias)
    c_skip = 1 / (1 + 0.002**2 + 0.09)
    x = torch.randn(2, *d.state_shape)
    z_cond = torch.randn(2, 4, *d.state_shape)
    denoised = d.denoise(x, torch.full((2,), 0.002), z_cond, torch.zeros(2, 4, dtype=torch.long))
    torch.testing.assert_close(denoised, d.clamp_output(c_skip * x))


@pytest.mark.parametrize(("p", "n"), [(0.0, 20), (0.5, 200), (1.0, 20)])
def test_random_switching_happens_with_its_probability(p, n):
    torch.manual_seed(0)
    random.seed(0)
    d = tiny_dynamics(diffusion=DiffusionConfig(random_switch=p))
    batch = random_batch("dynamics", 1, 6)
    switched = sum(d.loss(batch)[1]["switched"] for _ in range(n))
    expected, sd = n * p, (n * p * (1 - p)) ** 0.5
    assert abs(switched - expected) <= 4 * sd + 1e-9


def test_a_switched_second_term_is_conditioned_on_ds_prediction():
    d = tiny_dynamics()
    randomize_output_layer(d, scale=1.0)
    batch = random_batch("dynamics", 4, 6)
    logs = {}
    for p in (0.0, 1.0):
        d.random_switch = p
        torch.manual_seed(1)  # same noise in both runs
        logs[p] = d.loss(batch)[1]
    assert logs[0.0]["loss_term1"] == logs[1.0]["loss_term1"]
    assert logs[0.0]["loss_term2"] != logs[1.0]["loss_term2"]
    assert (logs[0.0]["switched"], logs[1.0]["switched"]) == (0.0, 1.0)


def test_a_switched_term_conditions_on_the_prediction_without_gradient():
    # DIAMOND computes the fed-back prediction without gradient: the second term's loss reaches D only directly
    # without the dynamics gradient E's latents carry none, so the stacked conditioning has gradient only if
    # the prediction fed back into it has
    d = tiny_dynamics(diffusion=DiffusionConfig(random_switch=1.0), dynamics_grad=False)
    randomize_output_layer(d, scale=1.0)
    seen, logs = conditioning_of_each_term(d, random_batch("dynamics", 4, 6))
    assert logs["switched"] == 1.0 and not seen[1].requires_grad


def test_masked_targets_do_not_count():
    torch.manual_seed(0)
    d = tiny_dynamics(diffusion=DiffusionConfig(random_switch=0.0))
    randomize_output_layer(d)
    batch = random_batch("dynamics", 4, 5)
    batch["mask_obs"][:2, 4] = False  # the targets of the first two segments are padding
    torch.manual_seed(3)
    masked, _ = d.loss(batch)
    changed = dict(batch, obs=batch["obs"].clone())
    changed["obs"][:2, 4] = 255 - changed["obs"][:2, 4]
    torch.manual_seed(3)
    assert torch.equal(d.loss(changed)[0], masked)


def test_latents_and_imagined_latents_stay_inside_the_clamp():
    torch.manual_seed(0)
    d = tiny_dynamics()
    with torch.no_grad():
        for p in d.parameters():
            p.mul_(50)
    randomize_output_layer(d, scale=50.0)
    z = d.encode(random_batch("dynamics", 8, 4)["obs"])  # (8, 4, 4, 8, 8)
    assert z.shape == (8, 4, *d.state_shape) and z.abs().max() <= 3.0
    assert z.abs().max() > 2.0  # the clamp was exercised, not just a small output
    z_next = d.imagine_step(z, torch.zeros(8, 4, dtype=torch.long))
    assert z_next.shape == (8, *d.state_shape) and z_next.abs().max() <= 3.0 + 1e-5  # the last Euler step lands on D


def test_imagine_step_is_seeded_by_its_generator():
    d = tiny_dynamics(diffusion=DiffusionConfig(s_churn=1.0))
    randomize_output_layer(d)
    z = torch.randn(2, 4, *d.state_shape).clamp(-3, 3)
    a = torch.zeros(2, 4, dtype=torch.long)
    one = d.imagine_step(z, a, torch.Generator().manual_seed(5))
    two = d.imagine_step(z, a, torch.Generator().manual_seed(5))
    other = d.imagine_step(z, a, torch.Generator().manual_seed(6))
    assert torch.equal(one, two) and not torch.equal(one, other)


def test_state_shape_follows_the_encoder():
    assert tiny_dynamics().state_shape == (4, 8, 8)
    from jedi.models.dynamics import LatentDiffusion

    assert LatentDiffusion(4).state_shape == (16, 8, 8)  # the paper's 16x8x8 = 1024-dim latent


@pytest.mark.parametrize("p", [-0.1, 1.5])
def test_the_random_switch_is_a_probability(p):
    with pytest.raises(ValueError, match="random_switch is a probability"):
        DiffusionConfig(random_switch=p)


def same_weights(reference, **diffusion) -> object:
    """A tiny dynamics with `reference`'s weights and its diffusion settings changed by `diffusion`."""
    other = tiny_dynamics(clamp=None, diffusion=DiffusionConfig(**diffusion))
    other.load_state_dict(reference.state_dict())
    return other


def term_and_sample(dynamics, z_cond, actions, z_target, seed: int = 0) -> tuple:
    """One loss term's loss and prediction, and one imagined step, under fixed seeds."""
    torch.manual_seed(seed)
    loss, x_hat = dynamics.term(z_cond, actions, z_target, torch.ones(z_cond.shape[0], dtype=torch.bool))
    sample = dynamics.imagine_step(z_cond, actions, torch.Generator().manual_seed(seed))
    return loss, x_hat, sample


def plain_and_variant(seed: int, **diffusion) -> tuple:
    """A tiny dynamics, one with its weights and `diffusion` settings, and random states (B 3, n 4) and actions."""
    torch.manual_seed(seed)
    plain = tiny_dynamics(clamp=None)
    randomize_output_layer(plain)
    z_cond, z_target = torch.randn(3, 4, 4, 8, 8), torch.randn(3, 4, 8, 8)
    return plain, same_weights(plain, **diffusion), z_cond, z_target, torch.randint(0, 3, (3, 4))


def test_state_scale_is_d_on_rescaled_states():
    plain, scaled, z_cond, z_target, actions = plain_and_variant(1, state_scale=0.25)
    loss, x_hat, sample = term_and_sample(plain, z_cond, actions, z_target)
    loss_s, x_hat_s, sample_s = term_and_sample(scaled, 0.25 * z_cond, actions, 0.25 * z_target)
    torch.testing.assert_close(loss_s, loss)  # the same problem in D's units
    torch.testing.assert_close(x_hat_s, 0.25 * x_hat)
    torch.testing.assert_close(sample_s, 0.25 * sample)


def test_a_residual_d_draws_the_change_from_the_newest_conditioning_state():
    plain, residual, z_cond, z_target, actions = plain_and_variant(2, residual=True)
    last = z_cond[:, -1]  # (B, 4, 8, 8)
    loss, x_hat, sample = term_and_sample(plain, z_cond, actions, z_target - last)
    loss_r, x_hat_r, sample_r = term_and_sample(residual, z_cond, actions, z_target)
    torch.testing.assert_close(loss_r, loss)  # the target is the change
    torch.testing.assert_close(x_hat_r, last + x_hat)
    torch.testing.assert_close(sample_r, last + sample)


def test_a_residual_d_keeps_its_states_inside_the_clamp():
    dynamics = tiny_dynamics(clamp=1.0, diffusion=DiffusionConfig(residual=True, state_scale=0.1))
    randomize_output_layer(dynamics, scale=5.0)
    z_cond = torch.full((2, 4, 4, 8, 8), 0.99)
    sample = dynamics.imagine_step(z_cond, torch.zeros(2, 4, dtype=torch.long), torch.Generator().manual_seed(0))
    assert sample.abs().max() < 1.0 and (sample != 0.99).any()
    with pytest.raises(ValueError, match="state_scale"):
        DiffusionConfig(state_scale=0.0)


def test_cond_scale_divides_only_the_conditioning_states():
    plain, conditioned, z_cond, _, actions = plain_and_variant(3, cond_scale=0.5)
    x_sigma, sigma = torch.randn(3, 4, 8, 8), torch.full((3,), 0.7)
    torch.testing.assert_close(conditioned.network(x_sigma, sigma, z_cond, actions),
                               plain.network(x_sigma, sigma, 2 * z_cond, actions))
    assert not torch.allclose(conditioned.network(x_sigma, sigma, z_cond, actions),
                              plain.network(x_sigma, sigma, z_cond, actions))
    residual = same_weights(plain, residual=True, state_scale=0.1)
    assert residual.cond_scale == pytest.approx(0.1)  # the default: sigma_data * state_scale
    with pytest.raises(ValueError, match="cond_scale"):
        DiffusionConfig(cond_scale=0.0)


def test_the_hard_output_clamp_leaves_latents_inside_the_range_unchanged():
    z = torch.linspace(-5, 5, 101)
    tanh, hard = tiny_dynamics(clamp=3.0), tiny_dynamics(clamp=3.0, output_clamp="hard")
    inside = z.abs() < 3
    torch.testing.assert_close(hard.clamp_output(z)[inside], z[inside])
    assert hard.clamp_output(z).abs().max() == 3.0
    # the paper's C applied to E's output, already C(z), shrinks it by more than a frame's change near |z| = 1
    assert (tanh.clamp_output(torch.tensor(1.0)) - 1.0).abs() > 0.03
    with pytest.raises(ValueError, match="output_clamp"):
        tiny_dynamics(output_clamp="soft")
