# The same submitit launcher on this machine (no SLURM): every job of the sweep in its own
# process, side by side, each with its own log under <sweep dir>/.submitit/<job id>:
#   python -m experiments.nbv -m hydra/launcher=local seed=0,1,2 'method=[vista,random]'
# A crashed job leaves the others' results intact; rerunning the sweep resumes it. On a machine
# with several GPUs set hydra.launcher.gpus_per_node to spread the jobs over them.
defaults:
  - submitit_local

timeout_min: 240
gpus_per_node: 0
tasks_per_node: 1
cpus_per_task: 1
mem_gb: 8
nodes: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
