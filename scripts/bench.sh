#!/usr/bin/env bash
# Speed figures quoted in the README. Usage: scripts/bench.sh BUILD_DIR [--trainval]
# Prints labels/s end to end (PNG written) for both generators and both
# semantics at --jobs 1 and 2, then every Google Benchmark binary. With
# --trainval it also synthesises the nuScenes trainval-scale tables (~1.5 GB of
# JSON, a few minutes) and measures table load time and peak RSS.
set -euo pipefail
build=$(realpath "$1")
bin="$build/tools/bevforge"
work=${BENCH_DIR:-/tmp/bevforge-bench}
mkdir -p "$work"

labels_per_second() {  # the rate from the summary line "label time: X s (Y labels/s)"
  sed -n 's/^label time: .*(\(.*\) labels\/s)$/\1/p'
}

[ -d "$work/nuscenes" ] || "$bin" synth nuscenes "$work/nuscenes" --scenes 4 --samples 40 --seed 7 --version v1.0-mini >/dev/null
[ -d "$work/argoverse" ] || "$bin" synth argoverse "$work/argoverse" --logs 2 --frames 40 --seed 7 >/dev/null

echo "end to end, PNG written (labels/s):"
for mode in default roddick; do
  compat=(); [ "$mode" = roddick ] && compat=(--compat roddick)
  for jobs in 1 2; do
    rm -rf "$work/out"
    rate=$("$bin" generate nuscenes --dataroot "$work/nuscenes" --version v1.0-mini --out "$work/out" \
           --quiet --jobs "$jobs" "${compat[@]}" | labels_per_second)
    printf '  nuscenes   %-8s --jobs %s  %s\n' "$mode" "$jobs" "$rate"
    rm -rf "$work/out"
    rate=$("$bin" generate argoverse --root "$work/argoverse" --splits train1,val --out "$work/out" \
           --quiet --jobs "$jobs" "${compat[@]}" | labels_per_second)
    printf '  argoverse  %-8s --jobs %s  %s\n' "$mode" "$jobs" "$rate"
  done
done

# The same city with the real nuScenes sweep of the fixtures (../shared/fixtures,
# or $BEV_FIXTURES_DIR) in place of every synthetic one, each at its own
# sample's pose: the synthetic LiDAR puts a firing's returns in one azimuth
# bin and casts few shadows, a real sweep spreads them and casts many, which
# the trace pays for (README, Speed). Hard links: no copy of the camera images.
fixtures="${BEV_FIXTURES_DIR:-$(cd "$(dirname "$0")" && pwd)/../../shared/fixtures}"
real_sweep="$fixtures/nuscenes-real-sample/samples/LIDAR_TOP/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"
if [ -f "$real_sweep" ]; then
  if [ ! -d "$work/nuscenes-real-sweep" ]; then
    cp -al "$work/nuscenes" "$work/nuscenes-real-sweep.tmp"
    cp "$real_sweep" "$work/real-sweep.pcd.bin"
    for f in "$work/nuscenes-real-sweep.tmp"/samples/LIDAR_TOP/*.pcd.bin; do
      rm "$f" && ln "$work/real-sweep.pcd.bin" "$f"
    done
    mv "$work/nuscenes-real-sweep.tmp" "$work/nuscenes-real-sweep"
  fi
  echo "the real-sweep city, end to end (labels/s):"
  for preset in pon lss; do
    rm -rf "$work/out"
    rate=$("$bin" generate nuscenes --dataroot "$work/nuscenes-real-sweep" --version v1.0-mini --out "$work/out" \
           --quiet --jobs 1 --preset "$preset" | labels_per_second)
    printf '  nuscenes   %-8s --jobs 1  %s\n' "$preset" "$rate"
  done
else
  echo "the real-sweep city: skipped (no $real_sweep)"
fi
# The same for Argoverse: the fixture's real sweep (91 k returns of its two
# lidars) in place of every synthetic .ply.
real_ply="$fixtures/argoverse-real-sweep/d60558d2-d1aa-34ee-a902-e061e346e02a/lidar/PC_315971347819783000.ply"
if [ -f "$real_ply" ]; then
  if [ ! -d "$work/argoverse-real-sweep" ]; then
    cp -al "$work/argoverse" "$work/argoverse-real-sweep.tmp"
    cp "$real_ply" "$work/real-sweep.ply"
    find "$work/argoverse-real-sweep.tmp" -path '*/lidar/*.ply' | while read -r f; do
      rm "$f" && ln "$work/real-sweep.ply" "$f"
    done
    mv "$work/argoverse-real-sweep.tmp" "$work/argoverse-real-sweep"
  fi
  echo "the real-sweep Argoverse city, end to end (labels/s):"
  for preset in pon lss; do
    rm -rf "$work/out"
    rate=$("$bin" generate argoverse --root "$work/argoverse-real-sweep" --splits train1,val --out "$work/out" \
           --quiet --jobs 1 --preset "$preset" | labels_per_second)
    printf '  argoverse  %-8s --jobs 1  %s\n' "$preset" "$rate"
  done
else
  echo "the real-sweep Argoverse city: skipped (no $real_ply)"
fi

echo "ego/lidar views, nuScenes, end to end (labels/s):"
for preset in lss bevfusion-map "bevfusion-map --compat bevfusion"; do
  rm -rf "$work/out"
  # shellcheck disable=SC2086  # the preset string carries its own flags
  rate=$("$bin" generate nuscenes --dataroot "$work/nuscenes" --version v1.0-mini --out "$work/out" \
         --quiet --jobs 1 --preset $preset | labels_per_second)
  printf '  %-34s --jobs 1  %s\n' "$preset" "$rate"
done

echo "bevforge eval (scripts/bench_eval.py):"
/usr/bin/python3 "$(dirname "$0")/bench_eval.py" --bevforge "$bin" --work "$work"

echo "bevforge fuse (scripts/bench_fuse.py: a 40-sample scene, a 2 km city):"
/usr/bin/python3 "$(dirname "$0")/bench_fuse.py" --bevforge "$bin"

echo "start-up (scripts/bench_startup.py: --version and a 4-label generate, wall and CPU):"
/usr/bin/python3 "$(dirname "$0")/bench_startup.py" --bevforge "$bin"

echo "nuScenes load, the bench data's tables (one shot) and map files:"
BEV_BENCH_NUSCENES_ROOT="$work/nuscenes" BEV_BENCH_NUSCENES_VERSION=v1.0-mini \
  "$build/lib/bev_dataset_benchmark" --benchmark_filter='LoadTables/0|LoadMapLayers' 2>&1 | grep '^BM_'

if [ "${2:-}" = "--trainval" ]; then
  [ -d "$work/trainval" ] || "$bin" synth nuscenes "$work/trainval" --metadata-only --scale trainval --seed 1
  echo "trainval-scale table load:"
  BEV_BENCH_NUSCENES_ROOT="$work/trainval" "$build/lib/bev_dataset_benchmark" \
    --benchmark_filter=LoadTables 2>&1 | tail -n 4
fi

for b in "$build"/lib/*_benchmark; do
  [ "$(basename "$b")" = bev_dataset_benchmark ] && continue
  echo "== $(basename "$b")"
  "$b" --benchmark_min_time=0.2 2>&1 | grep -vE '^(\*\*\*|-{5,}|Run on|CPU Caches|  L[123]|Load Average)'
done
