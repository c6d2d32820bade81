# Slurm through submitit (S9; docs/cluster.md): each batch of the sweep is one Slurm job array,
# one single-threaded trial per array task. The results folder must be on a file system that
# the compute nodes share with the submitting node.
#   SLURM_PARTITION=cpu python -m pipeline.run -m experiment=paper hydra/launcher=slurm \
#     results_dir=/shared/casi/paper hydra.sweeper.max_batch_size=1350
# To try the same path on this machine: hydra/launcher=submitit_local.
defaults:
  - submitit_slurm
  - _self_

partition: ${oc.env:SLURM_PARTITION,null}   # or hydra.launcher.partition=NAME
account: ${oc.env:SLURM_ACCOUNT,null}       # or hydra.launcher.account=NAME
timeout_min: 30              # a paper trial takes seconds; this bounds a stuck one
cpus_per_task: 1             # one BLAS thread per trial (S9)
mem_gb: 2
array_parallelism: 256       # array tasks running at once
setup:                       # run in each job's shell before Python starts
  - export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
