# A Snakemake 7 profile for Slurm (snakemake --profile workflows/slurm ...): each subject
# is one sbatch job of one core; a subject's run takes seconds, images included.
cluster: "sbatch --job-name=osteoscale-{rule}-{wildcards} --cpus-per-task=1 --mem=1G --time=00:10:00 --output=slurm-%j.log"
jobs: 100
latency-wait: 30
keep-going: true
printshellcmds: true
