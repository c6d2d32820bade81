"""The robot and the experiment, in layers; each imports only the layers below it
(pyproject.toml ``[tool.importlinter]``, docs/design.md):

* :mod:`pipeline.run` - ``python -m pipeline.run``, the Hydra entry point;
* :mod:`pipeline.tools` - the benchmarks and the NLP cache command;
* :mod:`pipeline.campaign` - records written, resume, lock, manifest, chunks, status;
* :mod:`pipeline.loop` - one closed-loop trial: plan -> act -> observe -> record (S7);
* :mod:`pipeline.settings` - a trial's validated settings and the fidelity switches;
* :mod:`pipeline.method` - the paper's method: GP, ellipsoids, safety, metrics, MPC (S3-S6).
"""
