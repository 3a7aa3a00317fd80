"""The dream's numbers per imagined step, over the contexts whose real episode lasted that long: latent error,
pixel fidelity (PSNR, SSIM) of the decoded frames against the real ones, and R's agreement with the real reward and
termination."""

from __future__ import annotations

from typing import Any

import torch
from torchmetrics.functional.image import peak_signal_noise_ratio, structural_similarity_index_measure

from jedi.dream.contexts import Contexts
from jedi.dream.probe import Probe
from jedi.dream.rollout import Dream
from jedi.models.encoder import to_pixels
from jedi.models.reward_end import reward_class


def _per_step(values: torch.Tensor, valid: torch.Tensor) -> list[float | None]:
    """Mean over contexts (K, H) -> per step, where valid (None for a step no context reached)."""
    return [float(values[valid[:, t], t].mean()) if valid[:, t].any() else None for t in range(values.shape[1])]


def _image_scores(decoded: torch.Tensor, real: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """PSNR and SSIM (K, H) of decoded pixels against real ones, both (K, H, 3, H, W) in [-1, 1]."""
    k, h = decoded.shape[:2]
    a, b = decoded.flatten(0, 1).add(1).div(2), real.flatten(0, 1).add(1).div(2)  # (K H, 3, H, W) in [0, 1]
    psnr = peak_signal_noise_ratio(a, b, data_range=1.0, reduction="none", dim=(1, 2, 3))  # (K H,)
    ssim = structural_similarity_index_measure(a, b, data_range=1.0, reduction="none")  # (K H,)
    return psnr.view(k, h), ssim.view(k, h)


def _recall(hit: torch.Tensor, events: torch.Tensor) -> float | None:
    """The fraction of the (K, H) events that R got right; None without events."""
    return float(hit[events].mean()) if events.any() else None


@torch.no_grad()
def dream_metrics(dream: Dream, contexts: Contexts, probe: Probe) -> dict[str, Any]:
    """Per imagined step t = 1..H: `latent_error` (MSE of the imagined state against the encoded real one, as a
    fraction of the real states' variance), `psnr` / `ssim` of the decoded imagined frame against the real frame,
    `probe_psnr` / `probe_ssim` of the decoded real state (the probe's own floor; equal to a perfect score for a
    pixel plugin), `reward_agreement` (R's most likely reward sign equals the real one) and `end_agreement`
    (termination predicted, p > 0.5, exactly when the real episode ended there), each beside its `_base`: the
    agreement of always predicting no reward / no termination. `reward_recall` / `end_recall`: over all steps, the
    fraction of real nonzero rewards / terminations R got right (None when there was none), and their counts."""
    valid = contexts.valid  # (K, H)
    real_z = dream.real_z
    variance = real_z[valid].var().clamp_min(1e-12) if valid.any() else torch.tensor(1.0)
    latent = ((dream.z - real_z) ** 2).flatten(2).mean(-1) / variance  # (K, H)
    real = to_pixels(contexts.real_obs)  # (K, H, 3, H, W)
    decode = lambda z: probe(z.flatten(0, 1)).view(real.shape)  # noqa: E731
    psnr, ssim = _image_scores(decode(dream.z), real)
    probe_psnr, probe_ssim = _image_scores(decode(real_z), real)
    real_class = reward_class(contexts.real_reward)  # (K, H)
    reward_hit = (dream.reward_p.argmax(-1) == real_class).float()  # (K, H)
    end_hit = ((dream.end > 0.5).float() == contexts.real_terminated).float()  # (K, H)
    rewarded, ended = valid & (contexts.real_reward != 0), valid & contexts.real_terminated.bool()  # (K, H) each
    return {"steps": dream.z.shape[1], "contexts": int(valid.shape[0]), "real_steps": [int(v) for v in valid.sum(0)],
            "latent_error": _per_step(latent, valid), "psnr": _per_step(psnr, valid), "ssim": _per_step(ssim, valid),
            "probe_psnr": _per_step(probe_psnr, valid), "probe_ssim": _per_step(probe_ssim, valid),
            "reward_agreement": _per_step(reward_hit, valid), "end_agreement": _per_step(end_hit, valid),
            "reward_agreement_base": _per_step((~rewarded).float(), valid),
            "end_agreement_base": _per_step((~ended).float(), valid),
            "reward_events": int(rewarded.sum()), "reward_recall": _recall(reward_hit, rewarded),
            "end_events": int(ended.sum()), "end_recall": _recall(end_hit, ended)}

