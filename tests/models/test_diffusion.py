"""EDM identities, the training noise, the Karras schedule and the samplers."""

import math

import pytest
import torch

from jedi.models.diffusion import EDMPrecond, Sampler, TrainingNoise, karras_sigmas

SIGMAS = torch.tensor([2e-3, 0.05, 0.3, 1.0, 4.0, 20.0])


@pytest.mark.parametrize("sigma_data", [0.5, 1.0])
def test_perfect_f_reconstructs_x0_at_every_sigma(sigma_data):
    pre = EDMPrecond(sigma_data)
    x0 = torch.randn(6, 16, 8, 8, dtype=torch.float64) * sigma_data
    sigma = SIGMAS.double().view(-1, 1, 1, 1)
    x_sigma = x0 + sigma * torch.randn_like(x0)
    f_x = pre.target(x0, x_sigma, sigma)
    torch.testing.assert_close(pre.denoised(x_sigma, sigma, f_x), x0)


def test_denoiser_tends_to_the_data_as_sigma_goes_to_zero():
    pre = EDMPrecond(1.0)
    x0, eps, f_x = torch.randn(3, 4, 4, dtype=torch.float64), torch.randn(3, 4, 4, dtype=torch.float64), torch.ones(3, 4, 4)
    errors = []
    for s in (1.0, 1e-1, 1e-2, 1e-3, 1e-4):
        sigma = torch.tensor(s, dtype=torch.float64)
        errors.append((pre.denoised(x0 + sigma * eps, sigma, f_x) - x0).abs().max().item())
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)) and errors[-1] < 1e-3


def test_f_target_mse_is_edms_weighted_loss():
    pre = EDMPrecond(0.5)
    x0 = torch.randn(6, 3, 8, 8, dtype=torch.float64) * 0.5
    sigma = SIGMAS.double().view(-1, 1, 1, 1)
    x_sigma = x0 + sigma * torch.randn_like(x0)
    f_x = torch.randn_like(x0)  # any network output
    f_loss = ((f_x - pre.target(x0, x_sigma, sigma)) ** 2).mean(dim=(1, 2, 3))
    weight = (sigma**2 + 0.5**2) / (sigma * 0.5) ** 2  # EDM's lambda(sigma)
    edm_loss = (weight * (pre.denoised(x_sigma, sigma, f_x) - x0) ** 2).mean(dim=(1, 2, 3))
    torch.testing.assert_close(f_loss, edm_loss)


@pytest.mark.parametrize("sigma_data", [0.5, 1.0])
def test_preconditioning_gives_unit_variance_input_and_target(sigma_data):
    pre = EDMPrecond(sigma_data)
    s = SIGMAS.double()
    torch.testing.assert_close(pre.c_in(s) ** 2 * (s**2 + sigma_data**2), torch.ones_like(s))
    target_var = ((1 - pre.c_skip(s)) ** 2 * sigma_data**2 + pre.c_skip(s) ** 2 * s**2) / pre.c_out(s) ** 2
    torch.testing.assert_close(target_var, torch.ones_like(s))
    torch.testing.assert_close(EDMPrecond.c_noise(s), s.log() / 4)


def test_training_sigma_distribution():
    noise = TrainingNoise()
    sigma = noise.sample_sigma(200_000, generator=torch.Generator().manual_seed(0))
    assert sigma.min() >= 2e-3 and sigma.max() <= 20.0
    assert sigma.log().median().item() == pytest.approx(-0.4, abs=0.02)
    assert sigma.log().std().item() == pytest.approx(1.2, abs=0.02)


def test_offset_noise_is_shared_across_a_channel():
    noise = TrainingNoise(offset_noise=0.3)
    x0 = torch.zeros(4000, 2, 8, 8)
    x = noise.add_noise(x0, torch.ones(4000), generator=torch.Generator().manual_seed(0))
    per_channel_mean = x.mean(dim=(2, 3))  # (4000, 2): the offset survives averaging over pixels
    assert per_channel_mean.var().item() == pytest.approx(0.09 + 1 / 64, rel=0.1)
    assert x.var().item() == pytest.approx(1 + 0.09, rel=0.05)


def test_offset_noise_is_diamonds_a_fixed_std_per_channel_not_scaled_by_sigma():
    x0 = torch.zeros(4000, 2, 8, 8)
    sigma = torch.full((4000,), 0.01)
    diamond = TrainingNoise(offset_noise=0.3).add_noise(x0, sigma, generator=torch.Generator().manual_seed(0))
    assert diamond.mean(dim=(2, 3)).var().item() == pytest.approx(0.09, rel=0.1)  # x + 0.3 eps_c + sigma eps
    assert diamond.var().item() == pytest.approx(0.09 + 0.01**2, rel=0.1)


def test_the_offset_is_drawn_before_the_noise_as_diamond_draws_them():
    x0, sigma = torch.zeros(3, 2, 4, 4), torch.full((3,), 0.5)
    x = TrainingNoise(offset_noise=0.3).add_noise(x0, sigma, generator=torch.Generator().manual_seed(7))
    g = torch.Generator().manual_seed(7)
    offset = 0.3 * torch.randn(3, 2, 1, 1, generator=g)
    torch.testing.assert_close(x, offset + 0.5 * torch.randn(3, 2, 4, 4, generator=g))


@pytest.mark.parametrize("sigma", [0.01, 0.5, 3.0])
def test_the_f_target_has_unit_variance_at_the_total_noise_level(sigma):
    # EDM's preconditioning makes F's target unit-variance when computed at the noise's actual std, here
    # sqrt(sigma^2 + 0.3^2) (DIAMOND); computed at sigma alone, the target's variance at sigma 0.01 would be ~900
    noise, pre = TrainingNoise(offset_noise=0.3), EDMPrecond(sigma_data=1.0)
    g = torch.Generator().manual_seed(0)
    x0 = torch.randn(4000, 2, 8, 8, generator=g)  # std sigma_data
    s = torch.full((4000,), sigma)
    x_sigma = noise.add_noise(x0, s, generator=g)
    total = noise.total_sigma(s)  # (4000,)
    torch.testing.assert_close(total, (s**2 + 0.09).sqrt())
    assert pre.target(x0, x_sigma, total.view(-1, 1, 1, 1)).var().item() == pytest.approx(1.0, rel=0.05)


def test_karras_schedule():
    s = karras_sigmas(3, 2e-3, 5.0, 7.0)
    assert s.shape == (4,) and s[-1] == 0
    assert s[0].item() == pytest.approx(5.0, rel=1e-6) and s[-2].item() == pytest.approx(2e-3, rel=1e-5)
    assert s.dtype == torch.float32  # computed in float32, as DIAMOND's build_sigmas
    assert torch.all(s[:-1] > s[1:])
    mid = ((5.0 ** (1 / 7) + 0.5 * (2e-3 ** (1 / 7) - 5.0 ** (1 / 7))) ** 7)
    assert s[1].item() == pytest.approx(mid, rel=1e-5)


@pytest.mark.parametrize("order", [1, 2])
def test_a_perfect_point_mass_denoiser_lands_on_the_data(order):
    x0 = torch.randn(5, 16, 8, 8)
    sampler = Sampler(num_steps=3, order=order)
    x = sampler.sample(lambda x, sigma: x0, sampler.initial_noise(x0.shape))
    torch.testing.assert_close(x, x0)


def test_sampling_a_gaussian_with_its_ideal_denoiser_recovers_its_scale():
    sigma_data = 0.5

    def ideal(x, sigma):  # E[x0 | x_sigma] for x0 ~ N(0, sigma_data^2)
        return x * sigma_data**2 / (sigma.view(-1, 1) ** 2 + sigma_data**2)

    sampler = Sampler(num_steps=32, order=2, sigma_max=80.0, form="edm")  # EDM's start: N(0, sigma_max^2)
    g = torch.Generator().manual_seed(0)
    x = sampler.sample(ideal, sampler.initial_noise((20_000, 8), generator=g), generator=g)
    expected = sigma_data * 80 / math.sqrt(80**2 + sigma_data**2)  # the noise at sigma_max is not pure data scale
    assert x.std().item() == pytest.approx(expected, rel=0.02)


def test_churn_adds_seeded_noise():
    def denoise(x, sigma):
        return x * 0.5

    start = torch.ones(4, 3)
    plain = Sampler(num_steps=3).sample(denoise, start.clone())
    churn_a = Sampler(num_steps=3, s_churn=1.0).sample(denoise, start.clone(), generator=torch.Generator().manual_seed(1))
    churn_b = Sampler(num_steps=3, s_churn=1.0).sample(denoise, start.clone(), generator=torch.Generator().manual_seed(1))
    assert not torch.allclose(plain, churn_a)
    torch.testing.assert_close(churn_a, churn_b)


def test_diamonds_sampler_starts_from_unit_noise_and_edms_from_sigma_max():
    g = torch.Generator().manual_seed(0)
    diamond, edm = Sampler(sigma_max=5.0).initial_noise((50_000,), generator=g), Sampler(form="edm").initial_noise((50_000,))
    assert diamond.std().item() == pytest.approx(1.0, rel=0.02) and edm.std().item() == pytest.approx(5.0, rel=0.02)


@pytest.mark.parametrize("form", ["diamond", "edm"])
def test_with_churn_diamond_calls_d_at_sigma_and_edm_at_sigma_hat(form):
    calls = []

    def denoise(x, sigma):
        calls.append(sigma[0].item())
        return torch.zeros_like(x)

    x = torch.ones(2, 3)
    out = Sampler(num_steps=3, s_churn=1.0, form=form).sample(denoise, x.clone(), generator=torch.Generator().manual_seed(0))
    levels = karras_sigmas(3).tolist()[:-1]
    gamma = 1 / 3  # min(S_churn / steps, sqrt 2 - 1)
    assert calls == pytest.approx(levels if form == "diamond" else [s * (1 + gamma) for s in levels])
    assert torch.equal(out, torch.zeros(2, 3))  # the last Euler step (to sigma 0) returns D's estimate


def test_the_euler_slope_divides_by_sigma_hat():
    # with D = 0 each step is x <- x + (x / sigma_hat) (sigma_next - sigma_hat) = x sigma_next / sigma_hat, churn noise aside
    levels = karras_sigmas(3).tolist()
    seen = []

    def denoise(x, sigma):
        seen.append(x.clone())
        return torch.zeros_like(x)

    Sampler(num_steps=3, s_churn=1.0).sample(denoise, torch.ones(1, 1), generator=torch.Generator().manual_seed(0))
    g = torch.Generator().manual_seed(0)
    x = torch.ones(1, 1)
    for k, (s, s_next) in enumerate(zip(levels[:-1], levels[1:], strict=True)):
        s_hat = s * 4 / 3
        x = x + torch.randn(x.shape, generator=g) * (s_hat**2 - s**2) ** 0.5
        torch.testing.assert_close(seen[k], x)
        x = x * s_next / s_hat


@pytest.mark.parametrize("args", [{"num_steps": 0}, {"sigma_min": 0.0}, {"sigma_min": 6.0, "sigma_max": 5.0}])
def test_a_sampler_without_a_schedule_is_refused_when_built(args):
    with pytest.raises(ValueError, match="num_steps >= 1 and 0 < sigma_min < sigma_max"):
        Sampler(**args)
