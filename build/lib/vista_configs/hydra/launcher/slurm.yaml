# A sweep on a SLURM cluster through Hydra's submitit launcher (hydra-submitit-launcher), one
# array job per sweep with one task per study job:
#   python -m experiments.nbv -m hydra/launcher=slurm hydra.launcher.partition=gpu +preset=paper seed=0,1,2
# Results land in the sweep folder on the shared file system as with every launcher; submitit's
# own logs (stdout, stderr, pickles) go to <sweep dir>/.submitit/<job id>. Every field of
# hydra/launcher=submitit_slurm can be set the same way (hydra.launcher.<field>=...).
defaults:
  - submitit_slurm

partition: null           # null: the cluster's default partition
account: null
qos: null
timeout_min: 240          # per job; the paper-sized NBV job of all five methods takes about 25 min on an H100
gpus_per_task: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 64
nodes: 1
array_parallelism: 32     # jobs of one sweep running at once
max_num_timeout: 0        # a job that runs out of time is not requeued (resume it by rerunning the sweep)
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
