#!/bin/bash
# A SLURM job array running one sweep script in 4 shards, as `modpol submit
# scripts/sweep_reps_epsilon.rhai --array 4 --cpus 2 --time 1:00:00 -- --out=results`
# writes it (paths made absolute there). Adapt the paths and submit with
# `sbatch examples/cluster/sweep.sbatch` from the repository's folder.
# Every task runs the runs whose index is its task id mod 4; completed runs
# are skipped, so submitting again reruns only what is missing or failed.
#SBATCH --job-name=modpol-sweep_reps_epsilon
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --time=1:00:00
#SBATCH --output=results/logs/%A_%a.out
#SBATCH --error=results/logs/%A_%a.err
set -eu
exec ./target/release/modpol --quiet run scripts/sweep_reps_epsilon.rhai --shard auto -- --out=results
