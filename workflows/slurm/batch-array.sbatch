#!/usr/bin/env bash
# A Slurm job array over a cohort without Snakemake: task I of N runs every N-th subject
# (`osteoscale batch --shard I/N`); the shards together are the whole cohort. The last
# step, once all tasks are done, rebuilds the summary:
#
#   jobid=$(sbatch --parsable --array=1-16 workflows/slurm/batch-array.sbatch T.toml M.csv OUT)
#   sbatch --dependency=afterany:$jobid --wrap "osteoscale batch T.toml M.csv --output OUT --summary-only"
#
# Arguments after OUT go to `osteoscale batch` (e.g. --no-render, --force). OSTEOSCALE
# names the tool when it is not on the PATH. tests/workflow/slurm_job_array.sh runs this
# on a one-node Slurm.
#
#SBATCH --job-name=osteoscale-cohort
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=osteoscale-%A_%a.log
set -euo pipefail
template=$1 manifest=$2 output=$3
shift 3
tool=${OSTEOSCALE:-osteoscale}
"$tool" batch "$template" "$manifest" --output "$output" \
  --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" --jobs "${SLURM_CPUS_PER_TASK:-1}" --no-summary "$@"
