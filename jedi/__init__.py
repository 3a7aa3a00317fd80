"""jedi-mbrl: JEDI latent diffusion world models and the Atari100k Performance-Asymmetry protocol."""

__version__ = "0.1.0"
