"""The `jedi` command: the dispatcher, `jedi fit` / `jedi evaluate` and their Trainer."""
