# SLURM profile (snakemake-executor-plugin-slurm):
#   pip install snakemake-executor-plugin-slurm
#   snakemake --profile workflow/profiles/slurm
# The small run jobs (milliseconds of solver time each) are grouped so that one
# SLURM job runs many points in one allocation; cubes, analysis and figures are
# single jobs. Adjust slurm_partition / slurm_account to the cluster.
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
set-resources:
  run_creep:
    mem_mb: 500
    runtime: 10
  run_startup:
    mem_mb: 500
    runtime: 10
  run_first_activation:
    mem_mb: 500
    runtime: 10
  run_flow_curve:
    mem_mb: 500
    runtime: 10
  cube:
    mem_mb: 4000
    runtime: 30
  creep_features:
    mem_mb: 4000
    runtime: 30
  startup_features:
    mem_mb: 2000
    runtime: 30
  fits:
    mem_mb: 2000
    runtime: 30
# the run rules form group "runs" on the cluster only (locally a group would spawn
# one interpreter per job); bundle 100 independent points per SLURM job
groups:
  run_creep: runs
  run_startup: runs
  run_first_activation: runs
  run_flow_curve: runs
group-components:
  runs: 100
set-threads:
  run_creep: 1
  run_startup: 1
  run_first_activation: 1
  run_flow_curve: 1
