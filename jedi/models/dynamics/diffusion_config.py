"""`DiffusionConfig`: the EDM training, sampling and random-switch settings of every diffusion plugin, in one place."""

from __future__ import annotations

from dataclasses import dataclass

from jedi.models.diffusion import EDMPrecond, Sampler, SamplerForm, TrainingNoise


@dataclass(frozen=True)
class DiffusionConfig:
    """What `DiffusionDynamics` trains and samples with: `init_args.diffusion` of a diffusion plugin in YAML.

    The defaults are JEDI's (the paper's); DIAMOND's pixel plugin changes `sigma_data` and `random_switch`
    (`jedi.models.dynamics.pixel_diffusion.DIAMOND_DIFFUSION`). A key left out of the YAML keeps the plugin's default.
    """

    sigma_data: float = 1.0  # the states' standard deviation EDM's preconditioning assumes
    p_mean: float = -0.4  # training: log sigma ~ N(p_mean, p_std^2), clipped to [sigma_min_train, sigma_max_train]
    p_std: float = 1.2
    sigma_min_train: float = 2e-3
    sigma_max_train: float = 20.0
    offset_noise: float = 0.3  # DIAMOND's per-channel offset noise, in training and sampling
    sampling_steps: int = 3  # sampling: Karras levels from sigma_max down to sigma_min, then 0
    sampling_order: int = 1  # 1: Euler, 2: Heun
    sigma_min: float = 2e-3
    sigma_max: float = 5.0
    rho: float = 7.0
    s_churn: float = 0.0  # EDM's S_churn (1 for the stochastic variants)
    random_switch: float = 0.5  # probability that the next term conditions on D's one-step prediction
    sampler_form: SamplerForm = "diamond"  # DIAMOND's sampler (N(0, 1) start, churn calls D at sigma); `edm`: the textbook
    state_scale: float = 1.0  # D sees and draws states / state_scale (Stable Diffusion's latent scale factor)
    residual: bool = False  # D draws the change from the newest conditioning state, not the state
    cond_scale: float | None = None  # F sees the conditioning states / cond_scale; None: sigma_data * state_scale

    def __post_init__(self) -> None:
        if not 0.0 <= self.random_switch <= 1.0:
            raise ValueError(f"random_switch is a probability, got {self.random_switch}")
        if not self.state_scale > 0:
            raise ValueError(f"state_scale must be positive, got {self.state_scale}")
        if self.cond_scale is not None and not self.cond_scale > 0:
            raise ValueError(f"cond_scale must be positive or null, got {self.cond_scale}")

    def precond(self) -> EDMPrecond:
        """EDM's preconditioning (c_skip, c_out, c_in, c_noise) at `sigma_data`."""
        return EDMPrecond(self.sigma_data)

    def training_noise(self) -> TrainingNoise:
        """The training sigma distribution and the offset noise."""
        return TrainingNoise(self.p_mean, self.p_std, self.sigma_min_train, self.sigma_max_train, self.offset_noise)

    def sampler(self) -> Sampler:
        """The sampler imagination draws the next state with."""
        return Sampler(self.sampling_steps, self.sigma_min, self.sigma_max, self.rho, self.sampling_order, self.s_churn,
                       form=self.sampler_form)
