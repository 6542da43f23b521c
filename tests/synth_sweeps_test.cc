// `--lidar-sweeps` end to end on synthetic data: `synth nuscenes` writes the
// 20 Hz LIDAR_TOP sweeps between keyframes, the nuScenes reader follows their
// prev chain to the files that exist, and the labels accumulate them without
// losing a cell the keyframe alone saw.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"
#include "labels/label_view.h"
#include "synth/nuscenes_writer.h"
#include "testing/testing.h"

namespace bev {
namespace {

namespace nu = dataset::nuscenes;

// Every sample of a 1-scene synthetic dataset with `sweep_files` sweep files.
void CheckPreviousSweeps(int sweep_files, int samples) {
  const std::filesystem::path root = testing::MakeTempDir("synth-sweeps");
  synth::NuScenesSynthOptions options;
  options.output_dir = root;
  options.num_scenes = 1;
  options.samples_per_scene = samples;
  options.seed = 11;
  options.sweep_files = sweep_files;
  synth::WriteNuScenesDataset(options);
  const nu::Tables tables = nu::LoadTables(root, options.version, {});
  ASSERT_EQ(tables.samples.size(), static_cast<std::size_t>(samples));
  nu::SampleOptions sample_options;
  sample_options.lidar_sweeps = 9;
  sample_options.cameras = {"CAM_FRONT"};
  int accumulated = 0;
  for (nu::Index i = 0; i < tables.samples.size(); ++i) {
    const scene::Sample sample = nu::BuildSample(tables, i, sample_options);
    // The first keyframe has nothing before it; the others have the files
    // written before them (the chain ends at the first absent file).
    const bool first = tables.samples[i].prev == nu::kNone;
    ASSERT_EQ(sample.previous_sweeps.size(), first ? 0u : static_cast<std::size_t>(sweep_files))
        << i;
    for (std::size_t k = 0; k < sample.previous_sweeps.size(); ++k) {
      const scene::Sweep& sweep = sample.previous_sweeps[k];
      // 20 Hz, newest first (keyframes jitter by up to 4 ms per 0.5 s).
      EXPECT_NEAR(static_cast<double>(sample.sweep.timestamp - sweep.timestamp),
                  50000.0 * static_cast<double>(k + 1), 500.0 * static_cast<double>(k + 1));
      // Through its own pose the sweep's ground returns lie on the world's
      // ground plane z = 0 (synth's ground truth).
      int on_ground = 0;
      for (const Eigen::Vector3f& p : sweep.points)
        on_ground += std::abs((sweep.world_from_points * p.cast<double>()).z()) < 1e-3;
      EXPECT_GT(on_ground, static_cast<int>(sweep.points.size()) / 3);
      EXPECT_GT(sweep.points.size(), 20000u);
    }
    const LayerSet layers;  // visibility only: INVALID is bit 0
    labels::LabelContext context;
    context.layers = &layers;
    const GridSpec grid;
    const LabelBits one = labels::LabelCamera(sample, 0, grid, context);
    context.num_previous_sweeps = 9;
    const LabelBits many = labels::LabelCamera(sample, 0, grid, context);
    const int invalid = layers.invalid_bit();
    for (std::size_t c = 0; c < one.size(); ++c)
      ASSERT_GE((one.data()[c] >> invalid) & 1, (many.data()[c] >> invalid) & 1) << c;
    accumulated += !sample.previous_sweeps.empty();
  }
  EXPECT_EQ(accumulated, samples - 1);
  std::filesystem::remove_all(root);
}

TEST(SynthSweepsTest, ReaderFollowsTheDefaultSweepFile) { CheckPreviousSweeps(1, 3); }

TEST(SynthSweepsTest, ReaderFollowsAllNineSweepsWhenWritten) { CheckPreviousSweeps(9, 2); }

}  // namespace
}  // namespace bev
