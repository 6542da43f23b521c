#include <iostream>
#include <memory>
#include <sstream>

#include "fusemap/fuse_run.h"
#include "pipeline/name_list.h"
#include "pipeline/progress.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

struct FuseFlags {
  fusemap::FuseOptions options;
  std::string scenes_file;
  std::string layers;
  std::string band_type = "float32";
  std::string compression = "deflate";
  bool quiet = false;
};

int RunFuse(FuseFlags flags) {
  fusemap::FuseOptions& options = flags.options;
  if (!flags.scenes_file.empty()) options.selection.scenes = pipeline::ReadNameList(flags.scenes_file).names();
  std::stringstream layers(flags.layers);
  for (std::string name; std::getline(layers, name, ',');)
    if (!name.empty()) options.layers.push_back(name);
  options.band_type = flags.band_type == "uint8" ? fusemap::BandType::kUInt8 : fusemap::BandType::kFloat32;
  options.compression = flags.compression == "zstd" ? fusemap::Compression::kZstd : fusemap::Compression::kDeflate;
  std::unique_ptr<pipeline::Progress> progress;
  options.progress_start = [&](std::uint64_t total, const std::string& what) {
    progress = std::make_unique<pipeline::Progress>(what, total, stderr, !flags.quiet);
  };
  options.progress_advance = [&](std::uint64_t n) { progress->Advance(n); };
  options.progress_finish = [&] { progress->Finish(); };
  for (const fusemap::FusedMapReport& map : fusemap::RunFuse(options))
    std::cout << "wrote " << map.tif.string() << " (" << map.grid.width << "x" << map.grid.height << " at "
              << map.grid.resolution_m << " m, " << map.labels << " labels of " << map.samples << " samples, "
              << map.observed_cells << " cells observed, " << map.crs.name << ", " << map.seconds << " s) and "
              << map.preview.filename().string() << "\n";
  std::cout << "wrote " << (options.out_dir / "fuse.json").string() << "\n";
  return 0;
}

}  // namespace

void RegisterFuse(CLI::App& app, Action* action) {
  static FuseFlags flags_storage;
  FuseFlags* flags = &flags_storage;
  fusemap::FuseOptions& o = flags->options;
  CLI::App* sub = app.add_subcommand(
      "fuse",
      "Bayesian (log-odds) fusion of labels or predictions over cameras and time into georeferenced "
      "Cloud-Optimized GeoTIFF maps, one per scene (or one per --location), with a preview and fuse.json");
  sub->add_option("--labels", o.labels_dir, "A bevforge output with shards (--format shards or png,shards)")
      ->required()
      ->check(CLI::ExistingDirectory);
  sub->add_option("--pred", o.pred_dir,
                  "Fuse predictions keyed like the labels instead (as eval reads them); the labels' INVALID "
                  "still marks cells without an observation")
      ->check(CLI::ExistingDirectory);
  sub->add_option("--out", o.out_dir, "MAPDIR: <name>.tif, <name>.png, fuse.json")->required();
  auto* scene = sub->add_option("--scene", o.selection.scene, "Only this scene (nuScenes) / log (Argoverse)");
  sub->add_option("--scenes", flags->scenes_file, "Only the scenes / logs of this file (one a line)")->excludes(scene);
  sub->add_option("--location", o.selection.location,
                  "One map of every selected label at this location / city (camera labels do not record "
                  "theirs: this names it)");
  sub->add_option("--resolution", o.resolution_m, "Map cell size in metres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--prior", o.params.prior, "Prior probability of every layer")->capture_default_str();
  sub->add_option("--hit", o.params.hit, "P(layer) of a label cell with the layer's bit set")->capture_default_str();
  sub->add_option("--miss", o.params.miss, "P(layer) of a label cell with the bit clear")->capture_default_str();
  sub->add_option("--log-odds-clamp", o.params.clamp, "Bound on |log-odds|, applied after every update")
      ->capture_default_str();
  sub->add_option("--layers", flags->layers, "Fuse only these layers: a,b,... (labels.json names)");
  sub->add_option("--band-type", flags->band_type, "float32 (probability) or uint8 (round(255 p))")
      ->check(CLI::IsMember({"float32", "uint8"}))
      ->capture_default_str();
  sub->add_option("--compress", flags->compression, "deflate or zstd")
      ->check(CLI::IsMember({"deflate", "zstd"}))
      ->capture_default_str();
  sub->add_option("--block", o.block_cells, "Accumulation block side in cells (memory: 4 (layers + 1) N^2 bytes)")
      ->check(CLI::Range(64, 8192))
      ->capture_default_str();
  sub->add_flag("--quiet", flags->quiet, "No progress line");
  sub->callback([action, flags] { *action = [flags] { return RunFuse(*flags); }; });
}

}  // namespace bev::tools
