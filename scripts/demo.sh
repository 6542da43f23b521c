#!/usr/bin/env bash
# The README's main job: generate the demo datasets and run every tool on them.
# Usage: scripts/demo.sh BEVFORGE_BINARY OUTPUT_DIR
set -euo pipefail
bin=$(realpath "$1")
out=$(realpath -m "$2")
mkdir -p "$out"
step() { printf '\n== %s\n' "$*"; }

step "synthetic nuScenes dataset (2 scenes x 10 keyframes, 6 cameras, LiDAR, maps)"
"$bin" synth nuscenes "$out/nuscenes" --scenes 2 --samples 10 --seed 1 --version v1.0-mini

step "synthetic Argoverse 1.1 dataset (2 logs x 10 sweeps, 7 ring cameras, map_files)"
"$bin" synth argoverse "$out/argoverse" --logs 2 --frames 10 --seed 1

step "nuScenes labels (bevforge semantics)"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini --out "$out/labels/nuscenes"

step "nuScenes labels (--compat roddick: the reference scripts, pixel for pixel)"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --out "$out/labels/nuscenes-roddick" --compat roddick --quiet

step "Argoverse labels"
"$bin" generate argoverse --root "$out/argoverse" --splits train1,val --out "$out/labels/argoverse"

cat <<MSG

Demo finished. Results:
  datasets:          $out/nuscenes  $out/argoverse
  nuScenes labels:   $out/labels/nuscenes  (and -roddick)
  Argoverse labels:  $out/labels/argoverse
MSG
