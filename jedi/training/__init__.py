"""The Lightning callbacks of a fit: collection each epoch, checkpoints, diagnostics, the progress line, the final evaluation."""
