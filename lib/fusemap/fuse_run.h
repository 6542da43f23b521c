#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "fuse/log_odds.h"
#include "fusemap/cog_writer.h"
#include "fusemap/label_inputs.h"
#include "fusemap/map_crs.h"

namespace bev::fusemap {

// `bevforge fuse`: what to fuse and how (README, "Fused maps").
struct FuseOptions {
  std::filesystem::path labels_dir;  // a bevforge output with shards
  std::filesystem::path pred_dir;    // optional: predictions keyed like the labels
  std::filesystem::path out_dir;     // MAPDIR
  // selection.location: one map of every selected label there. Camera
  // labels (bevforge-sample-v1) do not record their location, so for them it
  // is required and names where they are.
  LabelSelection selection;
  double resolution_m = 0.25;
  fuse::FusionParams params;
  std::vector<std::string> layers;  // layer names to fuse; empty = all
  BandType band_type = BandType::kFloat32;
  Compression compression = Compression::kDeflate;
  int block_cells = 1024;  // accumulation block side: 4 * (layers + 1) * block_cells^2 bytes
  int preview_max_px = 2048;
  // Progress: start(total label-block visits, title), advance(n), finish().
  std::function<void(std::uint64_t, const std::string&)> progress_start;
  std::function<void(std::uint64_t)> progress_advance;
  std::function<void()> progress_finish;
};

struct FusedMapReport {
  std::string name;
  std::filesystem::path tif, preview;
  std::size_t labels = 0;
  std::size_t samples = 0;
  fuse::MapGrid grid;
  std::uint64_t observed_cells = 0;  // map cells with at least one observation
  MapCrs crs;
  double seconds = 0;
};

// Reads the labels, fuses one map per scene (or one of all selected scenes
// with selection.location), writes MAPDIR/<name>.tif (COG), <name>.png (the
// preview: viewer palette, legend, ego trajectory) and MAPDIR/fuse.json, each
// through a temp name. Throws InputError on bad input (labels, predictions),
// std::invalid_argument on options that do not fit the labels.
std::vector<FusedMapReport> RunFuse(const FuseOptions& options);

// The figure of a fused map read back (ReadFusedMap): its layers in the label
// palette, never-observed cells black, and the ego trajectory of its
// BEVFORGE_EGO_TRAJECTORY metadata in red. What fuse writes as the preview
// and `bevforge view MAP.tif` shows.
std::vector<std::uint8_t> FusedMapFigurePng(const FusedMap& map, const std::string& title);

}  // namespace bev::fusemap
