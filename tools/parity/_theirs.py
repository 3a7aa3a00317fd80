"""DIAMOND's side of tools/parity/diamond_parity.py: its modules from `--diamond-src`, changed only as the paper changes them
for JEDI, and every compared quantity computed by its code."""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import torch
from torch import nn

from jedi.models.encoder import to_pixels
from tools.parity._inputs import AGENT, SEED, SEGMENT_CASES, SEGMENT_LENGTHS, SIZES, agent_frames, grads, make_inputs, pixels


class SourceTree(importlib.abc.MetaPathFinder):
    """Finds the top-level modules of one source tree first (DIAMOND's `agent`, `models`, `utils`, ..., which import
    each other by those names); their submodules come from their packages' `__path__` as usual."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def find_spec(self, fullname: str, path: Sequence[str] | None = None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        """The spec of a top-level module of the tree, or None (a submodule, or a name the tree lacks)."""
        return None if path is not None else importlib.machinery.PathFinder.find_spec(fullname, [self.path])


def import_diamond(src: Path) -> SimpleNamespace:
    """DIAMOND's modules from its source tree (the `src/` folder of eloialonso/diamond)."""
    path = src / "src" if (src / "src").is_dir() else src
    if not (path / "models" / "diffusion" / "denoiser.py").is_file():
        raise SystemExit(f"diamond_parity: {src} is not DIAMOND's source tree (no src/models/diffusion/denoiser.py)")
    if not any(isinstance(f, SourceTree) and f.path == str(path) for f in sys.meta_path):
        sys.meta_path.insert(0, SourceTree(path))
    import data as data_module  # noqa: F401
    from data import Batch  # noqa: F401  (handed out through locals() below)
    from envs.world_model_env import WorldModelEnv, WorldModelEnvConfig  # noqa: F401
    from models import actor_critic as ac_module  # noqa: F401
    from models.diffusion.denoiser import Denoiser, DenoiserConfig, SigmaDistributionConfig  # noqa: F401
    from models.diffusion.diffusion_sampler import DiffusionSampler, DiffusionSamplerConfig  # noqa: F401
    from models.diffusion.inner_model import InnerModelConfig  # noqa: F401
    from models.rew_end_model import RewEndModel, RewEndModelConfig  # noqa: F401
    from utils import configure_opt  # noqa: F401

    return SimpleNamespace(**locals())


def diamond_models(d: SimpleNamespace, size: dict[str, Any]) -> dict[str, nn.Module]:
    """DIAMOND's modules at `size`, seeded; the JEDI ones changed only as the paper changes them."""
    a, f, p, j = size["actions"], size["frame"], size["pixel"], size["jedi"]
    torch.manual_seed(SEED)

    def denoiser(channels: int, c: dict[str, Any], sigma_data: float) -> nn.Module:
        cfg = d.InnerModelConfig(img_channels=channels, num_steps_conditioning=4, cond_channels=c["cond"], depths=c["depths"],
                                 channels=c["channels"], attn_depths=[0] * len(c["depths"]), num_actions=a)
        model = d.Denoiser(d.DenoiserConfig(inner_model=cfg, sigma_data=sigma_data, sigma_offset_noise=0.3))
        model.setup_training(d.SigmaDistributionConfig(loc=-0.4, scale=1.2, sigma_min=2e-3, sigma_max=20))
        return model

    class JediDenoiser(d.Denoiser):
        """The paper's change to DIAMOND's denoiser: the clamp s tanh(x / s) on D's output, no pixel quantization."""

        @torch.no_grad()
        def wrap_model_output(self, noisy_next_obs, model_output, cs):
            x = cs.c_skip * noisy_next_obs + cs.c_out * model_output
            return 3.0 * torch.tanh(x / 3.0)

    class LatentRewEnd(d.RewEndModel):
        """The paper's R: reads z_t and a_t (no pair), without downsampling; DIAMOND's modules otherwise."""

        def predict_rew_end(self, obs, act, next_obs=None, hx_cx=None):
            b, t = act.shape
            x = self.encoder(obs.flatten(0, 1), self.act_emb(act.flatten()))
            x, hx_cx = self.lstm(x.reshape(b, t, -1), hx_cx)
            logits = self.head(x)
            return logits[:, :, :-2], logits[:, :, -2:], hx_cx

    pixel = denoiser(3, p, 0.5)
    pixel_r = d.RewEndModel(d.RewEndModelConfig(lstm_dim=p["lstm"], img_channels=3, img_size=f, cond_channels=p["r_cond"],
                                                depths=p["r_depths"], channels=p["r_channels"],
                                                attn_depths=[0] * len(p["r_depths"]),
                                                num_actions=a))
    pixel_ac = d.ac_module.ActorCritic(d.ac_module.ActorCriticConfig(lstm_dim=p["lstm"], img_channels=3, img_size=f,
                                                                     channels=p["ac_channels"], down=[1] * len(p["ac_channels"]),
                                                                     num_actions=a))
    encoder = d.ac_module.ActorCriticEncoder(SimpleNamespace(img_channels=3, channels=j["e_channels"], down=j["e_down"]))
    latent = j["e_channels"][-1]
    side = f // 2 ** sum(j["e_down"])
    jedi = denoiser(latent, j, 1.0)
    jedi.__class__ = JediDenoiser
    levels = len(j["r_depths"])
    jedi_r = d.RewEndModel(d.RewEndModelConfig(lstm_dim=j["lstm"], img_channels=latent // 2, img_size=side * 2 ** (levels - 1),
                                               cond_channels=j["r_cond"], depths=j["r_depths"],
                                               channels=[j["r_channels"]] * levels,
                                               attn_depths=[0] * levels, num_actions=a))
    jedi_r.__class__ = LatentRewEnd
    jedi_r.encoder.downsamples = nn.ModuleList([nn.Identity()] * (levels + 1))  # the paper removes R's downsampling
    jedi_ac = d.ac_module.ActorCritic(d.ac_module.ActorCriticConfig(lstm_dim=j["lstm"], img_channels=latent, img_size=side,
                                                                    channels=[latent], down=[0], num_actions=a))
    jedi_ac.encoder = nn.Flatten()  # the paper's actor-critic reads the flattened latent
    models = {"pixel/denoiser": pixel, "pixel/reward_end": pixel_r, "pixel/actor_critic": pixel_ac, "jedi/encoder": encoder,
              "jedi/denoiser": jedi, "jedi/reward_end": jedi_r, "jedi/actor_critic": jedi_ac}
    with torch.no_grad():  # DIAMOND zero-initialises output convs, attention projections and heads: random ones test more
        for model in models.values():
            for p in model.parameters():
                if not p.any():
                    p.normal_(0, 0.1)
    return models


def weights_of(models: dict[str, nn.Module]) -> dict[str, dict[str, torch.Tensor]]:
    """The state dicts under DIAMOND's own names (the denoisers' inner models only, the encoder's Sequential)."""
    out = {}
    for name, model in models.items():
        if name.endswith("/denoiser"):
            model = model.inner_model
        elif name == "jedi/encoder":
            model = model.encoder
        out[name] = {k: v.detach().clone() for k, v in model.state_dict().items()}
    return out


class Loader:
    """What DIAMOND's WorldModelEnv reads of a DataLoader: its batch size, and batches of obs and act."""

    def __init__(self, obs: torch.Tensor, act: torch.Tensor, batch_size: int) -> None:
        self.batch_sampler = SimpleNamespace(batch_size=batch_size)
        self.obs, self.act = obs, act

    def __iter__(self) -> Iterator[SimpleNamespace]:
        b = self.batch_sampler.batch_size
        for i in range(0, len(self.obs) - b + 1, b):
            yield SimpleNamespace(obs=self.obs[i:i + b], act=self.act[i:i + b])


def diamond_outputs(d: SimpleNamespace, size: dict[str, Any], seed: int = SEED) -> tuple[dict[str, Any], dict[str, Any]]:
    """DIAMOND's weights and every compared quantity computed by DIAMOND's code."""
    inputs, models = make_inputs(size, seed), diamond_models(d, size)
    weights = weights_of(models)
    out: dict[str, Any] = {}
    b = size["batch"]
    for name in ("pixel", "jedi"):
        denoiser, r_model, ac = models[f"{name}/denoiser"], models[f"{name}/reward_end"], models[f"{name}/actor_critic"]
        encoder = models["jedi/encoder"]

        def encode(obs: torch.Tensor, mask: torch.Tensor, grad: bool = False, name: str = name) -> torch.Tensor:
            x = pixels(obs, mask)  # (B, L, 3, H, W)
            if name == "pixel":
                return x
            with torch.set_grad_enabled(grad):
                z = models["jedi/encoder"](x.flatten(0, 1))
                z = 3.0 * torch.tanh(z / 3.0)  # the paper's clamp on E's output
            return z.view(*x.shape[:2], *z.shape[1:])

        wm = inputs["wm"]
        states = encode(wm["obs"], wm["mask_obs"])
        if name == "jedi":
            out["jedi/encoder"] = states
        cond, act = states[:, :4], wm["action"][:, :4]
        noisy = inputs[f"noisy/{name}"]
        with torch.no_grad():
            cs = denoiser.compute_conditioners(inputs["sigma"])
            out[f"{name}/denoiser_F"] = denoiser.compute_model_output(noisy, cond.flatten(1, 2), act, cs)
            out[f"{name}/denoised"] = denoiser.denoise(noisy, inputs["sigma"], cond.flatten(1, 2), act)
            for churn in (0.0, 1.0):
                sampler = d.DiffusionSampler(denoiser, d.DiffusionSamplerConfig(num_steps_denoising=3, s_churn=churn))
                torch.manual_seed(seed + 1)
                out[f"{name}/sample" + ("_churn" if churn else "")], _ = sampler.sample(cond, act)
        z = encode(wm["obs"], wm["mask_obs"], grad=True)
        obs = torch.cat([z[:, :4], z[:, 4:].detach()], dim=1)  # JEDI's stop-gradient targets (pixels: no gradient anyway)
        batch = d.Batch(obs=obs, act=wm["action"], rew=None, end=None, trunc=None, mask_padding=wm["mask_obs"], info=None,
                        segment_ids=None)
        torch.manual_seed(seed + 2)
        loss, _ = denoiser(batch)
        loss.backward()
        out[f"{name}/loss"] = loss.detach()
        loss_grads = {f"denoiser.{k}": v for k, v in grads(denoiser.inner_model).items()}
        if name == "jedi":
            loss_grads |= {f"encoder.{k}": v for k, v in grads(encoder.encoder).items()}
        out[f"{name}/loss_grads"] = loss_grads
        r = inputs["r"]
        if name == "pixel":
            x = pixels(r["obs"], r["mask_step"])  # DIAMOND's episodes hold no final frame: it comes from info
            final = pixels(r["obs"], r["mask_obs"])
            info = [{"final_observation": final[i, int(r["terminated"][i].float().argmax()) + 1]} for i in range(b)]
            batch = d.Batch(obs=x, act=r["action"], rew=r["reward"], end=r["terminated"].long(), trunc=None,
                            mask_padding=r["mask_step"], info=info, segment_ids=None)
            loss, _ = r_model(batch)
            loss.backward()
            x[0, int(r["terminated"][0].float().argmax()) + 1] = info[0]["final_observation"]
            with torch.no_grad():
                rew, end, _ = r_model.predict_rew_end(x[:, :-1], r["action"][:, :-1], x[:, 1:])
            out[f"{name}/reward_end_grads"] = {f"reward_end.{k}": v for k, v in grads(r_model).items()}
        else:
            zr = encode(r["obs"], r["mask_obs"], grad=True)
            rew_g, end_g, _ = r_model.predict_rew_end(zr, r["action"])
            mask = r["mask_step"]
            loss = (nn.functional.cross_entropy(rew_g[mask], r["reward"][mask].sign().long().add(1))
                    + nn.functional.cross_entropy(end_g[mask], r["terminated"][mask].long()))  # DIAMOND's R loss lines
            loss.backward()
            rew, end = rew_g.detach(), end_g.detach()
            out[f"{name}/reward_end_grads"] = ({f"reward_end.{k}": v for k, v in grads(r_model).items()}
                                                | {f"dynamics.encoder.{k}": v for k, v in grads(encoder.encoder).items()})
        out[f"{name}/reward_logits"], out[f"{name}/end_logits"] = rew, end
        out[f"{name}/reward_end_loss"] = loss.detach()
        with torch.no_grad():
            hx = (torch.zeros(b, ac.lstm_dim), torch.zeros(b, ac.lstm_dim))
            logits, values = [], []
            for t in range(states.shape[1]):
                lg, v, hx = ac.predict_act_value(states[:, t], hx)
                logits.append(lg)
                values.append(v)
        out[f"{name}/ac_logits"], out[f"{name}/ac_values"] = torch.stack(logits, 1), torch.stack(values, 1)
        st = inputs["starts"]
        with torch.no_grad():
            start_states = encode(st["obs"], st["mask_obs"])
        env_cfg = d.WorldModelEnvConfig(horizon=size["horizon"], num_batches_to_preload=len(st["obs"]) // b,
                                        diffusion_sampler=d.DiffusionSamplerConfig(num_steps_denoising=3))
        env = d.WorldModelEnv(denoiser, r_model, Loader(start_states, st["action"], b), env_cfg)
        ac.setup_training(env, d.ac_module.ActorCriticLossConfig(backup_every=size["horizon"], gamma=0.985, lambda_=0.95,
                                                                 weight_value_loss=1.0, weight_entropy_loss=0.001))
        for call in range(2):
            captured = {}
            loop_send = ac.env_loop.send

            def send(n, loop_send=loop_send, captured=captured):
                result = loop_send(n)
                captured["result"] = result
                return result

            ac.env_loop = SimpleNamespace(send=send)
            torch.manual_seed(seed + 3 + call)
            loss, _ = ac()
            loss.backward()
            _, actions, rew_i, end_i, trunc_i, _, val, val_boot, _ = captured["result"]
            returns = d.ac_module.compute_lambda_returns(rew_i, end_i, trunc_i, val_boot, 0.985, 0.95)
            ac.env_loop = SimpleNamespace(send=loop_send)
            key = f"{name}/imagination{call + 1}"
            out |= {f"{key}/actions": actions.float(), f"{key}/reward": rew_i.float(), f"{key}/end": end_i.float(),
                    f"{key}/trunc": trunc_i.float(), f"{key}/values": val.detach(), f"{key}/lambda_returns": returns,
                    f"{key}/loss": loss.detach(), f"{key}/grads": grads(ac)}
    ret = inputs["returns"]
    out["lambda_returns"] = d.ac_module.compute_lambda_returns(ret["reward"], ret["end"], ret["trunc"], ret["value"], 0.985, 0.95)
    return weights, out


def diamond_structure(d: SimpleNamespace) -> dict[str, Any]:
    """What DIAMOND's code says beyond numbers: parameter shapes and weight-decayed names of its modules at the
    paper's sizes, where its `BatchSampler` puts segments, and its training config (`config/*.yaml`)."""
    import yaml

    models = diamond_models(d, SIZES["paper"])
    shapes = {name: {k: list(v.shape) for k, v in w.items()} for name, w in weights_of(models).items()}
    decayed = {}
    for name, model in models.items():
        inner = model.inner_model if name.endswith("/denoiser") else model.encoder if name == "jedi/encoder" else model
        optimizer = d.configure_opt(inner, 1e-4, 1e-2, 1e-8)
        ids = {id(p) for p in optimizer.param_groups[0]["params"]}
        decayed[name] = sorted(n for n, p in inner.named_parameters() if id(p) in ids)
    src = Path(d.path).parent
    configs = {name: yaml.safe_load((src / "config" / f"{name}.yaml").read_text())
               for name in ("trainer", "agent/default", "env/atari")}
    return {"shapes": shapes, "decayed": decayed, "segments": diamond_segments(d), "configs": configs}


def diamond_segments(d: SimpleNamespace, draws: int = 200_000) -> dict[str, dict[str, float]]:
    """The frequency of each (episode, first observation index) DIAMOND's `BatchSampler` draws, per case."""
    import tempfile

    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        dataset = d.data_module.Dataset(Path(tmp), save_on_disk=False)
        for length in SEGMENT_LENGTHS:
            zeros = torch.zeros(length)
            dataset.add_episode(d.data_module.Episode(torch.zeros(length, 3, 1, 1), zeros.long(), zeros, zeros.long(),
                                                      zeros.long(), {}))
        out = {}
        for case, (length, beyond) in SEGMENT_CASES.items():
            np.random.seed(SEED)
            # DIAMOND's __init__ passes the dataset to torch's Sampler.__init__, which newer torch no longer takes
            # (DIAMOND pins torch 2.4): set the attributes it would set; `sample()` is its own code
            sampler = object.__new__(d.data_module.BatchSampler)
            vars(sampler).update(dataset=dataset, rank=0, world_size=1, sample_weights=None, batch_size=1000,
                                 seq_length=length, can_sample_beyond_end=beyond)
            counts: dict[str, int] = {}
            for _ in range(draws // 1000):
                for s in sampler.sample():
                    assert s.stop - s.start == length
                    key = f"{s.episode_id},{s.start}"
                    counts[key] = counts.get(key, 0) + 1
            out[case] = {k: v / draws for k, v in sorted(counts.items())}
    return out


def diamond_agent(d: SimpleNamespace, num_actions: int = 4) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
    """A DIAMOND agent (its own `Agent` class, seeded random weights) at the sizes of tests/data/diamond_agent.yaml,
    for 64x64 frames; its state dict and its actor-critic's logits and values on seeded frames."""
    import yaml
    from agent import Agent, AgentConfig

    sizes = yaml.safe_load(AGENT.read_text())["model"]
    dyn, r, ac = sizes["dynamics"]["init_args"], sizes["reward_end"], sizes["actor_critic"]
    torch.manual_seed(SEED)
    cfg = AgentConfig(
        denoiser=d.DenoiserConfig(inner_model=d.InnerModelConfig(img_channels=3, num_steps_conditioning=4,
                                                                  cond_channels=dyn["cond_dim"],
                                                                  depths=dyn["depths"], channels=dyn["channels"],
                                                                  attn_depths=[0] * len(dyn["depths"])),
                                  sigma_data=0.5, sigma_offset_noise=0.3),
        rew_end_model=d.RewEndModelConfig(lstm_dim=r["lstm_dim"], img_channels=3, img_size=64, cond_channels=r["cond_dim"],
                                          depths=r["depths"], channels=[r["channels"]] * len(r["depths"]),
                                          attn_depths=[0] * len(r["depths"])),
        actor_critic=d.ac_module.ActorCriticConfig(lstm_dim=ac["lstm_dim"], img_channels=3, img_size=64,
                                                   channels=ac["encoder_channels"],
                                                   down=[int(x) for x in ac["encoder_downsample"]]),
        num_actions=num_actions)
    agent = Agent(cfg)
    with torch.no_grad():
        for p in agent.parameters():
            if not p.any():
                p.normal_(0, 0.1)
    frames = agent_frames()
    with torch.no_grad():
        hx = (torch.zeros(1, ac["lstm_dim"]), torch.zeros(1, ac["lstm_dim"]))
        logits, values = [], []
        for frame in frames:
            lg, v, hx = agent.actor_critic.predict_act_value(to_pixels(frame[None]), hx)
            logits.append(lg[0])
            values.append(v[0])
    return agent.state_dict(), {"logits": torch.stack(logits), "values": torch.stack(values)}
