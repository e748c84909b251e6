# Default profile (Snakemake picks up workflow/profiles/default automatically).
cores: 2
rerun-incomplete: true      # a killed run leaves no partial file (atomic writes), rerun the job
rerun-triggers: [mtime, params, input, software-env, code]
printshellcmds: true
show-failed-logs: true
latency-wait: 5
max-jobs-per-second: 100
