# One trial of the study (S7), composed from one file per sweep axis and per parameter block (S9).
#   python -m pipeline.run env=env2 human=to_robot planner=ca trial=3 results_dir=/tmp/r
# A sweep is an experiment file: python -m pipeline.run -m experiment=smoke
# Every number of the default options is also the default of its parameter dataclass (for code
# without Hydra); tests/pipeline/test_defaults.py fails if the two differ.
defaults:
  - env: env1
  - human: indep
  - planner: casi_06
  - world: default
  - robot: default
  - gp: default
  - reachability: default
  - safety: default
  - solver: ipopt
  - loop: default
  - fidelity: corrected                   # S11, S12: corrected (default) or original (docs/fidelity.md)
  - codegen: default                      # how the NLP is evaluated: compiled and cached, or interpreted
  - _self_
  - experiment: null
  - override hydra/sweeper: trials        # pre-flight, manifest, resume, progress (S9)
  - override hydra/launcher: joblib       # local parallel workers (S9)
  - override hydra/job_logging: quiet
  - override hydra/hydra_logging: sweep   # our progress lines, not the launchers' per-job lines

experiment_name: single      # names the results folder and the manifest
seed: 2021                   # S1.5 base seed; a trial's seed derives from (seed, env, human, trial)
trial: 0                     # S1.5 trial index, 0 .. n_trials - 1
n_trials: 30                 # S1.5 trials per (env, behaviour, planner)
results_dir: results/${experiment_name}

hydra:
  run:
    dir: ${results_subdir:${results_dir},.hydra/run}   # refuses an empty results_dir
  sweep:
    dir: ${results_subdir:${results_dir},.hydra/sweep}
    subdir: jobs             # one shared folder: the trial records are the per-job output
  output_subdir: null        # the trial record holds the resolved config; no per-job copies
  job:
    chdir: false
  # The local launcher (joblib) runs one worker per core (its n_jobs defaults to -1); choose
  # fewer with hydra.launcher.n_jobs=1. Cluster engines: hydra/launcher=ray_cluster or
  # hydra/launcher=slurm (docs/cluster.md). Launcher settings are not set here, so that every
  # launcher composes with this file.
