#!/usr/bin/env bash
# A spindle pipeline as a Slurm job array: array task K runs shard K of
# SPINDLE_SHARD_COUNT (`--shard auto` reads SLURM_ARRAY_TASK_ID). The
# pipeline file, its inputs and its out_dir sit on a file system every node
# mounts, so the shards share one cache and one set of Hive-partitioned
# tables. See deploy/README.md.
#   sbatch deploy/slurm/spindle-array.sh /shared/catalog/pipeline.toml
# Rerun shards 3 and 17 only (`spindle status OUT_DIR` lists the missing ones):
#   sbatch --array=3,17 deploy/slurm/spindle-array.sh /shared/catalog/pipeline.toml
#SBATCH --job-name=spindle
#SBATCH --array=0-49
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=spindle-%A_%a.log
set -euo pipefail

pipeline="${1:?usage: sbatch [--array=...] spindle-array.sh PIPELINE.toml}"
# The number of shards is the whole split, not the tasks of this submission:
# keep it equal to the --array range above, also when rerunning some shards.
export SPINDLE_SHARD_COUNT="${SPINDLE_SHARD_COUNT:-50}"
# Exit code 2: the shard completed and some items failed (errors/shard=K/).
exec "${SPINDLE_BIN:-spindle}" run "$pipeline" --shard auto --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet
