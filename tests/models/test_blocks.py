"""Blocks and the JEDI encoder: shapes, the latent clamp, initial identities."""

import pytest
import torch

from jedi.models.blocks import AdaGroupNorm, FourierFeatures, ResBlock, SmallResBlock, group_norm, init_lstm
from jedi.models.encoder import Encoder, soft_clamp, to_pixels


def test_encoder_maps_frames_to_16x8x8_latents_inside_the_clamp():
    torch.manual_seed(0)
    enc = Encoder()
    obs = torch.randint(0, 256, (4, 3, 64, 64), dtype=torch.uint8)
    z = enc(to_pixels(obs))
    assert z.shape == (4, 16, 8, 8) and z[0].numel() == 1024  # 12x smaller than 3*64*64
    with torch.no_grad():
        for p in enc.parameters():
            p.mul_(50)  # a wildly scaled encoder still cannot leave (-3, 3)
    z = enc(to_pixels(obs))
    assert z.abs().max() <= 3.0 and z.abs().max() > 2.9  # float32 tanh saturates to exactly 1


def test_a_patchify_stem_sees_each_patch_alone_and_gives_the_same_latent_shape():
    torch.manual_seed(0)
    enc = Encoder(channels=(16, 16, 16), downsample=(True, False, False), stem=4)  # 64 / 4 / 2 = 8
    obs = torch.randint(0, 256, (2, 3, 64, 64), dtype=torch.uint8)
    assert enc(to_pixels(obs)).shape == (2, 16, 8, 8)
    stem = enc.net[0]
    assert (stem.kernel_size, stem.stride, stem.padding) == ((4, 4), (4, 4), (0, 0))
    x = to_pixels(obs)
    y = x.clone()
    y[:, :, :4, :4] = -y[:, :, :4, :4]  # change one 4x4 patch only
    changed = (stem(x) - stem(y)).abs().sum(1) > 0  # (2, 16, 16) stem outputs that moved
    assert changed[:, 0, 0].all() and changed.sum() == 2  # exactly its own output position, in each frame
    with pytest.raises(ValueError, match="stem"):
        Encoder(stem=0)


def test_soft_clamp_is_the_identity_near_zero_and_bounded():
    z = torch.linspace(-0.05, 0.05, 11)
    torch.testing.assert_close(soft_clamp(z, 3.0), z, atol=2e-5, rtol=0)
    assert soft_clamp(torch.tensor([1e6, -1e6]), 3.0).tolist() == [3.0, -3.0]


def test_no_clamp_option():
    z = Encoder(clamp=None)
    with torch.no_grad():
        for p in z.parameters():
            p.mul_(50)
    assert z(to_pixels(torch.full((1, 3, 64, 64), 255, dtype=torch.uint8))).abs().max() > 3.0


def test_to_pixels_range():
    x = to_pixels(torch.tensor([0, 255], dtype=torch.uint8))
    assert x.tolist() == [-1.0, 1.0]


def test_padded_frames_are_mid_gray_as_diamonds_zero_padding():
    obs = torch.zeros(1, 3, 3, 2, 2, dtype=torch.uint8)  # three black frames, the first one padding
    x = to_pixels(obs, torch.tensor([[False, True, True]]))
    assert x[0, 0].eq(0).all() and x[0, 1:].eq(-1).all()


def test_group_norm_groups_follow_diamond():
    assert group_norm(16).num_groups == 1 and group_norm(64).num_groups == 2 and group_norm(160).num_groups == 5


def test_small_res_block_projects_the_skip_only_when_channels_change():
    assert isinstance(SmallResBlock(32, 32).skip, torch.nn.Identity)
    assert isinstance(SmallResBlock(32, 16).skip, torch.nn.Conv2d)


def test_adagn_with_zero_conditioning_weights_is_a_plain_group_norm():
    ada = AdaGroupNorm(64, 8)
    torch.nn.init.zeros_(ada.linear.weight)
    torch.nn.init.zeros_(ada.linear.bias)
    x = torch.randn(2, 64, 4, 4)
    torch.testing.assert_close(ada(x, torch.randn(2, 8)), torch.nn.functional.group_norm(x, 2, eps=1e-5))


def test_res_block_starts_as_the_identity_plus_its_last_convs_bias():
    block = ResBlock(64, 64, 16)  # DIAMOND zero-initialises the last conv's weight, not its bias
    x = torch.randn(2, 64, 8, 8)
    torch.testing.assert_close(block(x, torch.randn(2, 16)), x + block.conv2.bias[:, None, None])


def test_fourier_features_are_fixed_and_saved():
    ff = FourierFeatures(256)
    out = ff(torch.tensor([0.0, 0.5]))
    assert out.shape == (2, 256)
    torch.testing.assert_close(out[0, :128], torch.ones(128))  # cos(0) = 1
    assert "weight" in ff.state_dict() and not list(ff.parameters())
    with pytest.raises(ValueError):
        FourierFeatures(255)


@pytest.mark.parametrize("lstm", [torch.nn.LSTM(6, 4), torch.nn.LSTMCell(6, 4)])
def test_lstms_start_as_diamonds_forget_gate_bias_1_orthogonal_recurrent_weights(lstm):
    init_lstm(lstm)
    params = dict(lstm.named_parameters())
    bias_ih = next(v for k, v in params.items() if k.startswith("bias_ih"))
    bias_hh = next(v for k, v in params.items() if k.startswith("bias_hh"))
    weight_hh = next(v for k, v in params.items() if k.startswith("weight_hh"))
    assert bias_ih.tolist() == [0.0] * 4 + [1.0] * 4 + [0.0] * 8  # gates (input, forget, cell, output)
    assert not bias_hh.any()
    torch.testing.assert_close(weight_hh.T @ weight_hh, torch.eye(4))  # 16 x 4 with orthonormal columns
