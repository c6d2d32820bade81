"""A trial's settings: the typed, validated blocks of one trial, the fidelity switches, and
the reader that builds them from a composed config (names the file, key and value of a bad one).

Imports: ``pipeline.method`` (its parameter classes), ``envs2d``, ``records``; never Hydra's
runtime, the loop or the campaign.
"""
