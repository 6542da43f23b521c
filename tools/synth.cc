#include <cstdint>
#include <iostream>
#include <memory>
#include <string>

#include "synth/nuscenes_writer.h"
#include "tools/subcommands.h"

namespace bev::tools {
namespace {

void RegisterSynthNuScenes(CLI::App& synth, Action* action) {
  auto options = std::make_shared<synth::NuScenesSynthOptions>();
  auto scale = std::make_shared<std::string>("custom");
  CLI::App* sub = synth.add_subcommand("nuscenes", "Write a synthetic nuScenes v1.0 dataroot");
  sub->add_option("out", options->output_dir, "Output dataroot")->required();
  sub->add_option("--scenes", options->num_scenes, "Number of scenes")->check(CLI::PositiveNumber);
  sub->add_option("--samples", options->samples_per_scene, "Keyframes (2 Hz) per scene")
      ->check(CLI::PositiveNumber);
  sub->add_option("--seed", options->seed, "Seed: same seed, same bytes");
  sub->add_option("--version", options->version, "Table folder name (v1.0-mini, v1.0-trainval, ...)");
  sub->add_option("--map-version", options->map_version, "Map expansion version")
      ->check(CLI::IsMember({"1.0", "1.3"}));
  sub->add_flag("--metadata-only", options->metadata_only,
                "Tables only (with the radars' records), no images, point clouds or raster maps");
  sub->add_option("--scale", *scale, "Preset size: trainval (850 scenes), mini (10), custom")
      ->check(CLI::IsMember({"custom", "mini", "trainval"}));
  sub->add_option("--points", options->lidar_rays, "LiDAR rays per sweep (returns are fewer)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--sweep-files", options->sweep_files,
                  "Write the files of the last N LIDAR_TOP sweeps (20 Hz) before each keyframe and "
                  "of the camera sweeps in that time (0-9; the tables list every sweep)")
      ->check(CLI::Range(0, 9))
      ->capture_default_str();
  sub->callback([options, scale, action] {
    options->scale = *scale == "trainval" ? synth::NuScenesScale::kTrainval
                     : *scale == "mini"   ? synth::NuScenesScale::kMini
                                          : synth::NuScenesScale::kCustom;
    *action = [options] {
      const synth::NuScenesSynthReport r = synth::WriteNuScenesDataset(*options);
      std::cout << "bevforge synth nuscenes: wrote " << r.scenes << " scenes, " << r.samples
                << " samples, " << r.sample_data << " sample_data, " << r.annotations
                << " annotations to " << options->output_dir.string() << " (" << r.files
                << " files, " << r.bytes << " bytes) in " << r.seconds << " s\n";
      return 0;
    };
  });
}

}  // namespace

void RegisterSynth(CLI::App& app, Action* action) {
  CLI::App* synth = app.add_subcommand("synth", "Write synthetic datasets (test fixtures)");
  synth->require_subcommand(1);
  RegisterSynthNuScenes(*synth, action);
  RegisterSynthArgoverse(synth, action);
}

}  // namespace bev::tools
