"""Hydra sweeper of the study: validates every trial, writes the manifest, resumes (S9)."""
