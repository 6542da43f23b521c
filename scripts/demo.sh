#!/usr/bin/env bash
# The README's main job: generate the demo datasets and run every tool on them.
# Usage: scripts/demo.sh BEVFORGE_BINARY OUTPUT_DIR
set -euo pipefail
bin=$(realpath "$1")
out=$(realpath -m "$2")
mkdir -p "$out"
step() { printf '\n== %s\n' "$*"; }

step "synthetic nuScenes dataset (4 scenes x 10 keyframes, 6 cameras, LiDAR with 20 Hz sweeps, maps)"
"$bin" synth nuscenes "$out/nuscenes" --scenes 4 --samples 10 --seed 1 --version v1.0-mini

step "synthetic Argoverse 1.1 dataset (2 logs x 10 sweeps, 7 ring cameras, map_files)"
"$bin" synth argoverse "$out/argoverse" --logs 2 --frames 10 --seed 1

step "nuScenes labels (bevforge semantics, visibility from the keyframe and the earlier LiDAR sweep synth wrote), PNG layout and training shards with images"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini --out "$out/labels/nuscenes" \
  --lidar-sweeps 1 --format png,shards --embed-images --shard-samples 60

step "nuScenes labels (--compat roddick: the reference scripts, pixel for pixel)"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --out "$out/labels/nuscenes-roddick" --compat roddick --quiet

step "ego-centred 360-degree labels (--preset lss: 200 x 200 at 0.5 m, LSS/CVT layers), shards with the six cameras"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini --out "$out/labels/nuscenes-lss" \
  --preset lss --format png,shards --embed-images --quiet

step "BEVFusion's map targets bit for bit (--preset bevfusion-map --compat bevfusion), and by the default rules"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --out "$out/labels/nuscenes-bevfusion" --preset bevfusion-map --compat bevfusion --quiet
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --out "$out/labels/nuscenes-bevfusion-default" --preset bevfusion-map --quiet

step "HDMapNet's map lines (--preset hdmapnet) with vector ground truth (--vectors, 20 points an element)"
"$bin" generate nuscenes --dataroot "$out/nuscenes" --version v1.0-mini --out "$out/labels/nuscenes-hdmapnet" \
  --preset hdmapnet --vectors --vector-points 20 --quiet

step "Argoverse labels, PNG layout and shards"
"$bin" generate argoverse --root "$out/argoverse" --splits train1,val --out "$out/labels/argoverse" \
  --format png,shards

step "class statistics (visible cells only): loss weights and priors for the paper's config"
"$bin" stats "$out/labels/nuscenes"
"$bin" stats "$out/labels/argoverse"

step "train/val overlap of a naive split of the demo scenes, then a split without overlap"
printf 'scene-0001\nscene-0002\nscene-0003\n' > "$out/naive-train.txt"
printf 'scene-0004\n' > "$out/naive-val.txt"
"$bin" splits check --dataset nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --train "$out/naive-train.txt" --val "$out/naive-val.txt" --json "$out/naive-overlap.json"
"$bin" splits make --dataset nuscenes --dataroot "$out/nuscenes" --version v1.0-mini \
  --name demo --out "$out/splits" --val-fraction 0.25 --seed 1

step "figures: one label with its camera image, a contact sheet, the HTML gallery"
labels=("$out/labels/nuscenes"/*.png)  # a glob, not ls | head: pipefail + SIGPIPE
"$bin" view "${labels[0]}" --dataroot "$out/nuscenes" --out "$out/figure.png"
"$bin" view "$out/labels/nuscenes" --grid 12 --out "$out/contact-sheet.png"
"$bin" view "$out/labels/nuscenes" --grid 24 --dataroot "$out/nuscenes" --html "$out/gallery"
"$bin" view "$out/labels/argoverse" --grid 7 --dataroot "$out/argoverse" --out "$out/argoverse-sheet.png"

step "ego-centred labels (--preset lss) drawn forward up with the car, camera fields of view and images"
"$bin" view "$out/labels/nuscenes-lss" --grid 6 --dataroot "$out/nuscenes" --out "$out/ego-sheet.png"
"$bin" view "$out/labels/nuscenes-bevfusion" --grid 6 --out "$out/bevfusion-sheet.png"
"$bin" view "$out/labels/nuscenes-hdmapnet" --grid 6 --out "$out/hdmapnet-sheet.png"

step "the ground truth of a whole drive: the ego labels of scene-0001 fused into a georeferenced map (COG)"
"$bin" fuse --labels "$out/labels/nuscenes-lss" --out "$out/maps" --scene scene-0001
maps=("$out/maps"/*.tif)
"$bin" view "${maps[0]}" --out "$out/fused-map.png"

cat <<MSG

Demo finished. Results:
  datasets:          $out/nuscenes  $out/argoverse
  nuScenes labels:   $out/labels/nuscenes  (and -roddick; shards in labels/nuscenes/shards)
  ego labels (lss):  $out/labels/nuscenes-lss
  map labels:        $out/labels/nuscenes-bevfusion (BEVFusion's, bit for bit), -bevfusion-default,
                     $out/labels/nuscenes-hdmapnet (with <token>.vectors.json)
  fused map:         $out/maps/*.tif (COG), $out/fused-map.png
  Argoverse labels:  $out/labels/argoverse
  class statistics:  $out/labels/*/stats.json, stats.yaml
  splits:            $out/naive-overlap.json, $out/splits/
  figures:           $out/figure.png, $out/contact-sheet.png, $out/argoverse-sheet.png,
                     $out/ego-sheet.png (ego-centred lss labels), $out/bevfusion-sheet.png,
                     $out/hdmapnet-sheet.png
  gallery:           $out/gallery/index.html
MSG
