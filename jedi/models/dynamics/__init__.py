"""Dynamics plugins behind one small base class: JEDI's latent diffusion, DIAMOND's pixel diffusion, the ablations."""

from jedi.models.dynamics.base import Dynamics
from jedi.models.dynamics.diffusion_config import DiffusionConfig
from jedi.models.dynamics.diffusion_dynamics import DiffusionDynamics
from jedi.models.dynamics.latent_decoder import LatentDiffusionDecoder
from jedi.models.dynamics.latent_diffusion import LatentDiffusion
from jedi.models.dynamics.latent_mse import LatentMSE
from jedi.models.dynamics.pixel_diffusion import PixelDiffusion

__all__ = ["Dynamics", "DiffusionConfig", "DiffusionDynamics", "LatentDiffusion", "LatentDiffusionDecoder", "LatentMSE",
           "PixelDiffusion"]
