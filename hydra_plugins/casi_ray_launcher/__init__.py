"""Hydra launcher that runs the sweep's trials as tasks on an existing Ray cluster (S9)."""
