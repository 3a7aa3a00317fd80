"""Each ablation's defining property: no dynamics gradient into E, the decoder's gradient, MSE, no clamp, DIAMOND's loop."""

import pytest
import torch

from jedi.models.dynamics import DiffusionConfig, LatentDiffusion, LatentDiffusionDecoder, LatentMSE, PixelDiffusion
from jedi.models.dynamics.pixel_diffusion import quantize
from tests.models.tiny import FRAME, conditioning_of_each_term, random_batch, randomize_output_layer

TINY = {"encoder_channels": (8, 4), "encoder_downsample": (True, False), "channels": (16,), "cond_dim": 16, "frame_size": FRAME}


def encoder_grad(d: LatentDiffusion, batch: dict, seed: int = 0) -> torch.Tensor:
    """E's gradient (all parameters, flattened) from the dynamics loss on `batch`, noise drawn from `seed`."""
    d.zero_grad(set_to_none=False)
    torch.manual_seed(seed)
    loss, _ = d.loss(batch)
    loss.backward()
    return torch.cat([torch.zeros_like(p).flatten() if p.grad is None else p.grad.flatten() for p in d.encoder.parameters()])


def build(cls: type, seed: int = 0, **kwargs) -> LatentDiffusion:
    """A tiny dynamics model with D's output layer randomised (so gradients flow), same weights for the same seed."""
    torch.manual_seed(seed)
    d = cls(3, **(TINY | kwargs))
    torch.manual_seed(seed + 1)  # the decoder's own init must not shift D's output weights
    randomize_output_layer(d)
    return d


def test_without_the_dynamics_gradient_the_encoders_gradient_from_the_dynamics_loss_is_exactly_zero():
    batch = random_batch("dynamics", 4, 6)
    assert encoder_grad(build(LatentDiffusion), batch).abs().sum() > 0
    no_grad = build(LatentDiffusion, dynamics_grad=False)
    assert torch.count_nonzero(encoder_grad(no_grad, batch)) == 0
    assert no_grad.denoiser.conv_in.weight.grad.abs().sum() > 0  # D itself still learns


def test_the_decoders_reconstruction_gradient_reaches_the_encoder_in_proportion_to_its_weight():
    batch = random_batch("dynamics", 4, 6)
    teacher_forced = DiffusionConfig(random_switch=0.0)
    g0 = encoder_grad(build(LatentDiffusionDecoder, diffusion=teacher_forced, reconstruction_weight=0.0), batch)
    g1 = encoder_grad(build(LatentDiffusionDecoder, diffusion=teacher_forced, reconstruction_weight=1.0), batch)
    g2 = encoder_grad(build(LatentDiffusionDecoder, diffusion=teacher_forced, reconstruction_weight=2.0), batch)
    plain = encoder_grad(build(LatentDiffusion, diffusion=teacher_forced), batch)
    torch.testing.assert_close(g0, plain)  # weight 0: exactly JEDI's gradient
    # float32 rounding alone: each gradient is a sum over at most the batch's n pixel values, within n * eps of its
    # scale (the gamma_n bound of a sum); the residual adds g2, -2 g1 and g0, four such errors
    eps, n = torch.finfo(torch.float32).eps, batch["obs"].numel()
    rounding = 4 * n * eps * max(g.norm() for g in (g0, g1, g2))
    reconstruction = (g1 - g0).norm()
    assert reconstruction > 4 * rounding  # the reconstruction changes E's gradient (far beyond rounding) ...
    assert (g2 - g0 - 2 * (g1 - g0)).norm() <= rounding  # ... linearly in its weight (ignored or squared: >= it)


def test_the_decoder_maps_paper_latents_back_to_64x64_frames():
    d = LatentDiffusionDecoder(4)
    assert d.decoder(torch.zeros(2, 16, 8, 8)).shape == (2, 3, 64, 64)
    stem = LatentDiffusionDecoder(4, encoder_channels=(16, 16), encoder_downsample=(True, False), encoder_stem=4)
    assert stem.state_shape == (16, 8, 8) and stem.decoder(torch.zeros(2, 16, 8, 8)).shape == (2, 3, 64, 64)


def test_the_mse_predictor_is_deterministic_and_regresses_the_stop_gradient_next_latent():
    d = build(LatentMSE)
    z_cond, actions = torch.randn(4, 4, 4, 8, 8), torch.randint(0, 3, (4, 4))
    z_target = torch.randn(4, 4, 8, 8, requires_grad=True)
    torch.manual_seed(1)
    a = d.imagine_step(z_cond, actions)
    torch.manual_seed(2)
    b = d.imagine_step(z_cond, actions)
    torch.testing.assert_close(a, b, rtol=0, atol=0)  # no noise anywhere
    loss, z_hat = d.term(z_cond, actions, z_target, torch.ones(4, dtype=torch.bool))
    torch.testing.assert_close(z_hat.detach(), a)
    torch.testing.assert_close(loss, (a - z_target.detach()).pow(2).mean())  # plain MSE to the target latent
    loss.backward()
    assert z_target.grad is None


def test_without_the_clamp_latents_and_predictions_leave_the_clamp_range():
    big = torch.full((2, 1, 3, FRAME, FRAME), 255, dtype=torch.uint8)
    clamped, free = build(LatentDiffusion), build(LatentDiffusion, clamp=None)
    for d in (clamped, free):
        with torch.no_grad():
            for p in d.encoder.parameters():
                p.mul_(50)
    assert clamped.encode(big).abs().max() <= 3.0
    assert free.encode(big).abs().max() > 3.0
    x = torch.full((2, 4, 8, 8), 10.0)
    torch.testing.assert_close(free.clamp_output(x), x)
    assert clamped.clamp_output(x).max() < 3.0


def on_uint8_grid(x: torch.Tensor) -> bool:
    """Whether every value of x is one of the 256 levels k / 255 * 2 - 1 (up to float rounding)."""
    levels = (x + 1) / 2 * 255
    return bool(((levels - levels.round()).abs() < 1e-3).all() and x.min() >= -1 and x.max() <= 1)


def test_quantize_gives_the_256_levels_of_a_uint8_frame():
    x = torch.linspace(-1.5, 1.5, 1001)
    q = quantize(x)
    assert on_uint8_grid(q) and q.min() == -1 and q.max() == 1
    assert ((x - q).abs() <= 2 / 255 + 1e-6)[(x >= -1) & (x <= 1)].all()  # rounding down by less than a level


PIXEL_TINY = {"channels": (8, 8), "depths": (1, 1), "attention": (False, False), "cond_dim": 16, "frame_size": FRAME}


def test_pixel_diffusion_states_are_the_frames_and_samples_are_quantized_frames():
    torch.manual_seed(0)
    d = PixelDiffusion(3, **PIXEL_TINY)
    randomize_output_layer(d, scale=1.0)
    obs = torch.randint(0, 256, (2, 5, 3, FRAME, FRAME), dtype=torch.uint8)
    x = d.encode(obs)  # (2, 5, 3, 16, 16)
    torch.testing.assert_close(((x + 1) / 2 * 255).round().to(torch.uint8), obs)
    assert d.encoder_parameters() == [] and d.state_shape == (3, FRAME, FRAME)
    nxt = d.imagine_step(x[:, :4], torch.zeros(2, 4, dtype=torch.long))
    assert nxt.shape == (2, 3, FRAME, FRAME)
    assert on_uint8_grid(nxt)


def test_pixel_diffusion_always_conditions_its_second_term_on_its_detached_first_prediction():
    torch.manual_seed(0)
    d = PixelDiffusion(3, **PIXEL_TINY)
    randomize_output_layer(d, scale=1.0)
    batch = random_batch("dynamics", 4, 6)
    seen, logs = conditioning_of_each_term(d, batch)
    assert logs["switched"] == 1.0
    newest = seen[1][:, -1]  # the second term's newest conditioning frame
    assert not newest.requires_grad  # DIAMOND feeds the prediction back without gradient
    assert not torch.equal(newest, d.encode(batch["obs"])[:, 4])  # it is not the real frame
    assert on_uint8_grid(newest)


@pytest.mark.parametrize("cls", [LatentDiffusion, LatentMSE, LatentDiffusionDecoder, PixelDiffusion])
def test_every_plugin_trains_and_imagines_through_the_same_interface(cls):
    kwargs = PIXEL_TINY if cls is PixelDiffusion else TINY
    torch.manual_seed(0)
    d = cls(3, **kwargs)
    batch = random_batch("dynamics", 2, 6)
    loss, logs = d.loss(batch)
    assert loss.dim() == 0 and torch.isfinite(loss) and logs["loss"] == pytest.approx(loss.item())
    states = d.encode(batch["obs"])
    assert states.shape == (2, 6, *d.state_shape)
    assert d.imagine_step(states[:, :4], batch["action"][:, :4]).shape == (2, *d.state_shape)


def test_the_stem_decoder_draws_detail_inside_a_patch():
    # a pixel checkerboard: one value per 4x4 patch (a nearest 4x upsampling) leaves at least MSE 1 on every
    # patch's inner 2x2 pixels under a 3x3 conv, i.e. >= 0.25; the mirrored stem gives each pixel its own channel
    torch.manual_seed(0)
    decoder = LatentDiffusionDecoder(4, encoder_channels=(8, 8), encoder_downsample=(True, False), encoder_stem=4).decoder
    target = (torch.arange(64)[:, None] + torch.arange(64)).remainder(2).float().mul(2).sub(1).expand(2, 3, 64, 64)
    z = torch.zeros(2, 8, 8, 8)
    optimizer = torch.optim.Adam(decoder.parameters(), lr=1e-2)
    for _ in range(150):
        loss = torch.nn.functional.mse_loss(decoder(z), target)  # (2, 3, 64, 64)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert loss.item() < 0.05
