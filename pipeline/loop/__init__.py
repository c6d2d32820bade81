"""The closed loop (S7): one trial from settings to a :class:`~pipeline.loop.trial.TrialOutcome`
(plan -> act -> observe), its seed and its initial model. Pure computation: writes no file.

Imports: ``pipeline.settings``, ``pipeline.method``, ``envs2d``, ``records``.
"""
