"""The run directory's files: its lock, its checkpoints and its scores.json."""
