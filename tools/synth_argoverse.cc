#include <iostream>
#include <memory>
#include <string>

#include "synth/argoverse_writer.h"
#include "tools/subcommands.h"

namespace bev::tools {

void RegisterSynthArgoverse(CLI::App* synth_subcommand, Action* action) {
  auto options = std::make_shared<synth::ArgoverseSynthOptions>();
  CLI::App* sub = synth_subcommand->add_subcommand(
      "argoverse", "Write a synthetic Argoverse 1.1 tracking dataset (logs + map_files)");
  sub->add_option("out", options->output_dir, "Output root")->required();
  sub->add_option("--logs", options->num_logs, "Number of logs (alternating MIA, PIT)")
      ->check(CLI::NonNegativeNumber);
  sub->add_option("--frames", options->frames_per_log, "LiDAR sweeps (10 Hz) per log")
      ->check(CLI::PositiveNumber);
  sub->add_option("--seed", options->seed, "Seed: same seed, same bytes");
  sub->add_option("--splits", options->splits, "Split folders, logs dealt round-robin")
      ->delimiter(',');
  sub->add_option("--points", options->lidar_rays, "LiDAR rays per sweep (returns are fewer)")
      ->check(CLI::PositiveNumber);
  sub->callback([options, action] {
    *action = [options] {
      const synth::ArgoverseSynthReport r = synth::WriteArgoverseDataset(*options);
      std::cout << "bevforge synth argoverse: wrote " << r.logs << " logs, " << r.sweeps
                << " sweeps (" << r.lidar_points << " points), " << r.images << " images ("
                << r.dropped_images << " dropped on purpose), " << r.annotations
                << " annotations to " << options->output_dir.string() << " (" << r.files
                << " files, " << r.bytes << " bytes) in " << r.seconds << " s\n";
      return 0;
    };
  });
}

}  // namespace bev::tools
