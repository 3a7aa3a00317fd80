"""Dynamics plugins: JEDI's latent diffusion (and the ablations), behind one small base class."""

from jedi.models.dynamics.base import Dynamics
from jedi.models.dynamics.latent_diffusion import LatentDiffusion

__all__ = ["Dynamics", "LatentDiffusion"]
