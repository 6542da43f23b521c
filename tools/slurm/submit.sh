#!/usr/bin/env bash
# Queues a partitioned `bevforge generate` on Slurm: an array of N tasks (one
# partition each, bevforge-array.sbatch) and a merge job that runs only if every
# task succeeded (--dependency=afterok). The merged shards land in OUT/merged/.
#
#   tools/slurm/submit.sh -n 16 -o /scratch/run1 [-b bevforge] [-w] [-s "--partition=cpu"] \
#       nuscenes --dataroot /data/nuscenes --version v1.0-trainval --split roddick-train
#
# -n N tasks   -o OUT run dir   -b binary (default: bevforge on PATH)
# -w wait for the merge job to finish (exit status = the merge job's)
# -s extra sbatch arguments for both jobs (quoted, word-split)
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
tasks="" out="" binary="$(command -v bevforge || true)" wait="" extra=""
while getopts "n:o:b:ws:" opt; do
  case "$opt" in
    n) tasks="$OPTARG" ;;
    o) out="$OPTARG" ;;
    b) binary="$OPTARG" ;;
    w) wait="--wait" ;;
    s) extra="$OPTARG" ;;
    *) sed -n '2,14p' "$0" >&2; exit 64 ;;
  esac
done
shift $((OPTIND - 1))
dataset="${1:-}"
[ $# -gt 0 ] && shift
if [ -z "$tasks" ] || [ -z "$out" ] || [ -z "$binary" ] || [ -z "$dataset" ]; then
  sed -n '2,14p' "$0" >&2
  exit 64
fi
[[ "$tasks" =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: -n must be a positive integer" >&2; exit 64; }
mkdir -p "$out/logs"
out="$(cd "$out" && pwd)"
binary="$(cd "$(dirname "$binary")" && pwd)/$(basename "$binary")"

# shellcheck disable=SC2086
array_id=$(sbatch --parsable $extra --array="0-$((tasks - 1))" \
  --chdir="$out" --output="$out/logs/generate-%A_%a.log" \
  --export="ALL,BEVFORGE=$binary,BEV_DATASET=$dataset,BEV_OUT=$out" \
  "$here/bevforge-array.sbatch" "$@")
array_id="${array_id%%;*}"

parts=()
for ((i = 0; i < tasks; ++i)); do parts+=("$out/part-$i"); done
# shellcheck disable=SC2086
merge_id=$(sbatch --parsable $wait $extra --job-name=bevforge-merge \
  --dependency="afterok:$array_id" --kill-on-invalid-dep=yes \
  --chdir="$out" --output="$out/logs/merge-%j.log" \
  --wrap="$(printf '%q ' "$binary" merge "$out/merged" "${parts[@]}")")
echo "array job $array_id ($tasks tasks), merge job ${merge_id%%;*}; merged output: $out/merged"
