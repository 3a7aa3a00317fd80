"""Data side of training: episode replay and the online replay DataModule."""
