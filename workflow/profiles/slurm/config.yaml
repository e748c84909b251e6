# SLURM profile (snakemake-executor-plugin-slurm):
#   pip install -c environment-files/requirements.txt -e '.[slurm]'
#   snakemake --profile workflow/profiles/slurm
# A run job is one batch (a row of a sweep, <= runs.batch_size points, seconds of
# solver time); the run jobs are grouped so that one SLURM job runs several
# batches in one allocation. Cubes, analyses and figures are single jobs with the
# resources their rules declare. Adjust slurm_partition / slurm_account to the cluster.
#
# Numba compilation (rule warmup, `hlcreep warmup`): the kernels are compiled into
# numba's on-disk cache, about a minute of one core; a process that finds them there
# loads them in about a second. The warm-up rule runs once, as the first SLURM job,
# and every job that solves waits for it. For the others to find its cache:
#   * put the cache on a filesystem every node sees: the default, __pycache__ beside
#     the kernel sources, is shared when the checkout is; otherwise export
#     NUMBA_CACHE_DIR=/shared/path/numba-cache before snakemake (the jobs inherit it;
#     it is part of the warm-up's key, so a new directory is warmed again);
#   * numba keys its cache by CPU model: on a partition of mixed CPUs, or without a
#     shared filesystem, each node compiles once on first use. Run `hlcreep warmup` once
#     per node (or per CPU type) beforehand, e.g. `srun -N <nodes> --ntasks-per-node=1
#     hlcreep warmup`, or build it into the node image; concurrent warm-ups on one
#     cache queue behind a lock, so one node never compiles the same kernels twice.
executor: slurm
jobs: 50
rerun-incomplete: true
latency-wait: 60
printshellcmds: true
default-resources:
  slurm_partition: "standard"
  mem_mb: 1000
  runtime: 20
  cpus_per_task: 1
# the run rules (run_<protocol>, one per protocol of hlcreep/workflow/protocols.py)
# form group "runs" on the cluster only (locally a group would spawn one
# interpreter per job); bundle 20 batches per SLURM job
groups:
  run_creep: runs
  run_startup: runs
  run_first_activation: runs
  run_flow_curve: runs
group-components:
  runs: 20
