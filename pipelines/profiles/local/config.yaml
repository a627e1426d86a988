# Snakemake profile: a sonopeen pipeline's workflow on this machine
# (`sonopeen-pipeline export DIR --snakemake OUT`, then
# `snakemake -s OUT/Snakefile --profile pipelines/profiles/local`).
# Every core; the runs and analyses' memory requests are checked against the machine's.
cores: all
# A job stopped half-way (Ctrl-C, a crash) is redone: a run continues its partial recording.
rerun-incomplete: true
# The cache key of a recording is its file name (configuration and software hashed), so a
# recording that exists is never redone for a changed Snakefile; an analysis is redone when
# its inputs or its options (params) change.
rerun-triggers: [mtime, params, input]
keep-going: true
printshellcmds: true
