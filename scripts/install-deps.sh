#!/usr/bin/env bash
# Installs the Debian 12 packages bevforge builds and tests with, only those missing.
# Runs as root (or via sudo when available); a no-op when everything is present.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev        # poses, frame chains
  libgeos-dev          # polygon validity, clipping, STRtree
  nlohmann-json3-dev   # small JSON (map expansion, calibration, outputs)
  libsimdjson-dev      # the >1 GB nuScenes tables, parsed on demand
  libcli11-dev         # the command line
  libopencv-imgproc-dev  # fillConvexPoly / fillPoly / polylines: pixel-exact --compat roddick and --compat bevfusion
  libpng-dev           # 16-bit label PNGs
  libdeflate-dev       # inflating plain greyscale PNGs (labels, eval score maps) ≈3x faster than zlib
  libjpeg62-turbo-dev  # camera JPEGs (synthetic data, viewer)
  libarchive-dev       # tar shards
  libgdal-dev          # bevforge fuse: fused maps written as Cloud-Optimized GeoTIFFs (COG driver)
  gdal-bin python3-gdal  # tests/fuse_e2e_test.py checks those maps with gdalinfo and osgeo.gdal/osr
  libgtest-dev libgmock-dev libbenchmark-dev
  clang-14 libclang-rt-14-dev  # the sanitizer build of make test (tests + fuzzers): libFuzzer needs clang's runtime
  python3-numpy python3-pil python3-jsonschema python3-pytest
  python3-scipy        # tests: compat drivable area against scipy.ndimage.map_coordinates itself
  python3-shapely python3-opencv  # tests: the BEVFusion protocol, independently, with the devkit's libraries
  chromium             # headless check of the `view --html` gallery page
  python3-torch        # python/bevforge_data reader and its training test
  munge slurmctld slurmd slurm-client  # tests/slurm_test.py: a one-node Slurm on localhost
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
