"""Neural network components: encoder, diffusion dynamics, reward/termination model, actor-critic."""
