"""The agent: optimizers, the world model, imagination, the actor-critic, the `Agent` LightningModule and its policy."""
