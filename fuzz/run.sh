#!/usr/bin/env bash
# Runs every libFuzzer target of a BEV_FUZZ build, one process at a time.
#   fuzz/run.sh BUILD_DIR LIBFUZZER_FLAGS...   e.g. -runs=100000 or -max_total_time=10
# Seeds: fuzz/corpus/<target>/ (copied into BUILD_DIR/corpus/<target>/, which
# the run grows; the repository's seeds are never written), plus the real
# fixtures (../shared/fixtures, or $BEV_FIXTURES_DIR) where present, read-only.
# A crash, sanitizer report, leak, timeout (-timeout, default 10 s per input) or
# OOM (-rss_limit_mb, 2048) leaves its input in BUILD_DIR/findings/ and makes
# this script exit 1 after all targets ran. FUZZ_TARGETS="a b" runs only those.
set -uo pipefail
# UB aborts (the build uses -fno-sanitize-recover); print where it happened.
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1}"

build="$1"
shift
here="$(cd "$(dirname "$0")" && pwd)"
fixtures="${BEV_FIXTURES_DIR:-$here/../../shared/fixtures}"
findings="$build/findings"
mkdir -p "$findings"

targets=(${FUZZ_TARGETS:-nuscenes_tables nuscenes_records nuscenes_map_expansion nuscenes_pcd_bin
  argoverse_calibration argoverse_pose argoverse_labels argoverse_ply argoverse_npy
  label_png label_png_chunks label_npy tar_shard shard_manifest shard_index labels_json fuse_inputs
  rle_deflate})

# The largest input libFuzzer makes (-max_len): room for the seeds; larger
# inputs only slow every execution down.
max_len() {
  case "$1" in
    tar_shard | fuse_inputs) echo 16384 ;;
    nuscenes_tables | nuscenes_records | label_png) echo 8192 ;;
    *) echo 4096 ;;
  esac
}

# Real-data seeds for a target, as a directory (empty when the fixtures are
# absent). Files over the target's -max_len are left out.
fixture_seeds() {
  local target="$1" dir="$build/fixture-seeds/$1" limit
  limit=$(max_len "$1")
  rm -rf "$dir"
  mkdir -p "$dir"
  [ -d "$fixtures" ] || { echo "$dir"; return; }
  local nu="$fixtures/nuscenes-real-sample" av="$fixtures/argoverse-real-sweep"
  local files=()
  case "$target" in
    nuscenes_tables)
      for f in "$nu"/v1.0-mini/*.json; do
        [ -f "$f" ] && [ "$(stat -c %s "$f")" -lt "$limit" ] &&
          { printf '%s\n' "$(basename "$f" .json)"; cat "$f"; } > "$dir/$(basename "$f")"
      done ;;
    nuscenes_records) for f in "$nu"/v1.0-mini/*.json; do
        [ -f "$f" ] && [ "$(stat -c %s "$f")" -lt "$limit" ] &&
          { printf '\x07'; cat "$f"; } > "$dir/$(basename "$f")"
      done ;;
    argoverse_calibration) files=("$av"/*/vehicle_calibration_info.json) ;;
    argoverse_pose) files=("$av"/*/poses/*.json "$av"/*/city_info.json) ;;
    argoverse_labels) files=("$av"/*/per_sweep_annotations_amodal/*.json) ;;
    label_png) files=("$fixtures"/bevfusion-reference/expected/*.png) ;;
  esac
  for f in "${files[@]}"; do
    [ -f "$f" ] && [ "$(stat -c %s "$f")" -lt "$limit" ] && cp "$f" "$dir/"
  done
  echo "$dir"
}

failed=()
for target in "${targets[@]}"; do
  binary="$build/fuzz/fuzz_$target"
  [ -x "$binary" ] || { echo "fuzz: $binary not built" >&2; failed+=("$target"); continue; }
  corpus="$build/corpus/$target"
  mkdir -p "$corpus"
  cp -n "$here/corpus/$target"/* "$corpus/" 2>/dev/null
  dict=()
  [ -f "$here/dicts/$target.dict" ] && dict=("-dict=$here/dicts/$target.dict")
  log="$build/logs/$target.log"
  mkdir -p "$(dirname "$log")"
  echo "fuzz: $target $*"
  "$binary" "$corpus" "$(fixture_seeds "$target")" "${dict[@]}" -timeout=10 -max_len="$(max_len "$target")" \
    -print_final_stats=1 -artifact_prefix="$findings/$target-" "$@" > "$log" 2>&1
  status=$?
  grep -E '^stat::number_of_executed_units|^stat::peak_rss_mb|^#[0-9]+.*DONE' "$log" | tr '\n' ' '
  echo
  if [ $status -ne 0 ]; then
    echo "fuzz: $target FAILED (exit $status), input in $findings/, log $log:" >&2
    grep -E -A 30 'ERROR|FINDING|runtime error|deadly signal|timeout|out-of-memory' "$log" | head -60 >&2
    failed+=("$target")
  fi
done
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzz: ${#failed[@]} target(s) failed: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz: ${#targets[@]} targets, no findings"
