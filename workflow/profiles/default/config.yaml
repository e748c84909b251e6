# Default profile (Snakemake picks up workflow/profiles/default automatically).
cores: 2
rerun-incomplete: true      # a killed run leaves no partial file (atomic writes), rerun the job
rerun-triggers: [mtime, params, input, software-env, code]
printshellcmds: true
show-failed-logs: true
latency-wait: 5
max-jobs-per-second: 100
# every job is a run: block (hlcreep.workflow.jobs) executed in a thread of the
# Snakemake process instead of a new interpreter each: the ~3 s of interpreter
# start, imports and numba-cache load are paid once per workflow, not per job,
# and no job process can outlive a killed Snakemake.
force-use-threads: true
# the ILP scheduler costs seconds per decision on a large DAG; jobs here are
# independent and uniform, so greedy scheduling loses nothing
scheduler: greedy
