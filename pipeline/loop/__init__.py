"""The closed loop (S7): one trial from settings to a :class:`~pipeline.loop.trial.TrialOutcome`
(plan -> act -> observe -> record), its seed and its initial model. Pure computation: writes no
file.

``trial`` (the loop: :func:`~pipeline.loop.trial.run_trial`), ``controller`` (plan and learn),
``execution`` (how the robot executes its control), ``recording`` (the step records, the
trajectory and the summary), ``initial`` (the initial dataset and GP fit), ``context`` (the
planners and initial models shared by the trials of one owner), ``seeds`` (S1.5).

Imports: ``pipeline.settings``, ``pipeline.method``, ``envs2d``, ``records``.
"""
