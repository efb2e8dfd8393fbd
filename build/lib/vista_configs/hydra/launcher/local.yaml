# The same submitit launcher on this machine (no SLURM): every job of the sweep in its own
# process, side by side, each with its own log under <sweep dir>/.submitit/<job id>:
#   python -m experiments.nbv -m hydra/launcher=local seed=0,1,2 'method=[vista,random]'
# A crashed job leaves the others' results intact; rerunning the sweep resumes it. submitit sets
# CUDA_VISIBLE_DEVICES to the first gpus_per_node devices for every job (0 would hide the GPUs),
# so all jobs share GPU 0 here, as experiments/paper_sweep.sh's jobs do.
defaults:
  - submitit_local

timeout_min: 240
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 1
mem_gb: 8
nodes: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
