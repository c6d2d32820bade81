"""The campaign: running trials safely and writing their records, the results folder's lock,
the sweep's manifest and chunks, status, progress, provenance and the ablation's runs.

Imports: ``pipeline.loop``, ``pipeline.settings``, ``pipeline.method``, ``envs2d``, ``records``.
Hydra's plugins (``hydra_plugins/``) are thin adapters over this layer.
"""
