# SLURM profile (snakemake-executor-plugin-slurm):
#   pip install -c environment-files/requirements.txt -e '.[slurm]'
#   snakemake --profile workflow/profiles/slurm
# A run job is one batch (a row of a sweep, <= runs.batch_size points, seconds of
# solver time); the run jobs are grouped so that one SLURM job runs several
# batches in one allocation. Cubes, analyses and figures are single jobs with the
# resources their rules declare. Adjust slurm_partition / slurm_account to the cluster.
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
