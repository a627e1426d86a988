# Snakemake profile: a sonopeen pipeline's workflow on a Slurm cluster, through
# snakemake-executor-plugin-slurm (`sonopeen-pipeline export DIR --snakemake OUT`, then
# `snakemake -s OUT/Snakefile --profile pipelines/profiles/slurm`). Every run, analysis and
# the report is one `sbatch` job with the threads, mem_mb and runtime the export computed;
# the outputs land in the pipeline's folder (a shared file system), as with
# `sonopeen-pipeline run`.
executor: slurm
# Jobs queued or running at once.
jobs: 200
# A run that reaches its time limit is stopped by Slurm's SIGTERM with its partial
# recording finished; each retry continues it (`sonopeen run --resume`), asking for as much
# time again as the attempt before.
retries: 3
rerun-incomplete: true
rerun-triggers: [mtime, params, input]
keep-going: true
# Outputs written on a compute node may show up late on the login node's file system.
latency-wait: 60
printshellcmds: true
# Your cluster's partition and account, when it needs them:
# default-resources:
#   slurm_partition: "compute"
#   slurm_account: "my-project"
