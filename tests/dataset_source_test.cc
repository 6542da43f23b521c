// DatasetSource against the files: `bevforge synth` writes small datasets and
// the expectations below come from reading their JSON tables and folders
// directly (nlohmann, std::filesystem), not from the readers behind the source.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/files.h"
#include "pipeline/dataset_source.h"
#include "pipeline/generate_argoverse.h"
#include "pipeline/generate_nuscenes.h"
#include "pipeline/label_spec.h"
#include "testing/testing.h"

namespace bev::pipeline {
namespace {

namespace fs = std::filesystem;

int RunBevforge(const std::string& args) {
  const std::string command = std::string(BEV_BINARY) + " " + args + " > /dev/null";
  return std::system(command.c_str());
}

nlohmann::json Table(const fs::path& root, const std::string& name) {
  return nlohmann::json::parse(ReadFileText(root / "v1.0-mini" / (name + ".json")));
}

LabelRunOptions RunOptions(const std::string& dataset, const std::string& preset) {
  LabelRunOptions run;
  LabelSpecRequest request;
  request.preset = preset;
  run.spec = ResolveLabelSpec(request, dataset);
  return run;
}

class NuScenesSourceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::MakeTempDir("source-nuscenes"));
    ASSERT_EQ(RunBevforge("synth nuscenes " + root_->string() +
                          " --scenes 2 --samples 3 --seed 5 --version v1.0-mini"),
              0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }
  // Per sample token: its scene name, timestamp and keyframe camera tokens.
  struct SampleFacts {
    std::string scene;
    std::int64_t timestamp = 0;
    std::set<std::string> camera_tokens;
  };
  static std::map<std::string, SampleFacts> Facts() {
    std::map<std::string, std::string> scene_name;
    for (const auto& s : Table(*root_, "scene")) scene_name[s["token"].get<std::string>()] = s["name"].get<std::string>();
    std::map<std::string, std::string> channel_of_sensor;
    for (const auto& s : Table(*root_, "sensor"))
      if (s["modality"] == "camera")
        channel_of_sensor[s["token"].get<std::string>()] = s["channel"].get<std::string>();
    std::map<std::string, std::string> sensor_of_calibration;
    for (const auto& c : Table(*root_, "calibrated_sensor"))
      sensor_of_calibration[c["token"].get<std::string>()] = c["sensor_token"].get<std::string>();
    std::map<std::string, SampleFacts> facts;
    for (const auto& s : Table(*root_, "sample"))
      facts[s["token"].get<std::string>()] = {scene_name.at(s["scene_token"].get<std::string>()),
                                              s["timestamp"].get<std::int64_t>(), {}};
    for (const auto& d : Table(*root_, "sample_data"))
      if (d["is_key_frame"].get<bool>() &&
          channel_of_sensor.count(
              sensor_of_calibration.at(d["calibrated_sensor_token"].get<std::string>())))
        facts.at(d["sample_token"].get<std::string>()).camera_tokens.insert(d["token"].get<std::string>());
    return facts;
  }
  static fs::path* root_;
};
fs::path* NuScenesSourceTest::root_ = nullptr;

TEST_F(NuScenesSourceTest, ItemsAreTheSamplesAndTheirKeyframeCameraImages) {
  const std::map<std::string, SampleFacts> facts = Facts();
  NuScenesGenerateOptions options;
  options.dataroot = *root_;
  options.version = "v1.0-mini";
  const std::unique_ptr<DatasetSource> source = MakeNuScenesSource(options);
  const LabelRunOptions run = RunOptions("nuscenes", "pon");
  const std::vector<std::string> groups = source->SelectGroups(run);
  EXPECT_EQ(std::set<std::string>(groups.begin(), groups.end()),
            (std::set<std::string>{"scene-0001", "scene-0002"}));
  GenerateSummary summary;
  source->Open(std::vector<bool>(groups.size(), true), &summary);
  ASSERT_EQ(source->num_items(), facts.size());
  std::set<std::string> samples_seen;
  for (std::size_t i = 0; i < source->num_items(); ++i) {
    const std::string sample = source->SampleKey(i);
    ASSERT_TRUE(facts.count(sample)) << sample;
    samples_seen.insert(sample);
    EXPECT_EQ(groups[source->ItemGroup(i)], facts.at(sample).scene);
    const ItemLabels cameras = source->ItemLabelsOf(i, /*camera_view=*/true);
    EXPECT_FALSE(cameras.unnamed);
    std::set<std::string> keys;
    for (const ItemLabel& label : cameras.labels) {
      keys.insert(label.key);
      EXPECT_EQ(label.stem, fs::path(label.key));  // <out>/<sample_data token>
    }
    EXPECT_EQ(keys, facts.at(sample).camera_tokens) << sample;
    const ItemLabels ground = source->ItemLabelsOf(i, /*camera_view=*/false);
    ASSERT_EQ(ground.labels.size(), 1u);
    EXPECT_EQ(ground.labels[0].key, sample);
    EXPECT_EQ(ground.labels[0].stem, fs::path(sample));
  }
  EXPECT_EQ(samples_seen.size(), facts.size());
}

TEST_F(NuScenesSourceTest, SceneLabelsKeyGroupsAndCameraLookups) {
  const std::map<std::string, SampleFacts> facts = Facts();
  const std::unique_ptr<DatasetSource> source =
      OpenDatasetSource(
          {.dataset = "nuscenes", .root = *root_, .version = "v1.0-mini", .labels_json = {}});
  ASSERT_NE(source, nullptr);
  // Every keyframe camera image and sample maps to its scene.
  const std::vector<GroupInfo> groups = source->Groups();
  const std::map<std::string, std::size_t> key_groups = source->KeyGroups();
  for (const auto& [sample, f] : facts) {
    EXPECT_EQ(groups.at(key_groups.at(sample)).name, f.scene);
    for (const std::string& token : f.camera_tokens)
      EXPECT_EQ(groups.at(key_groups.at(token)).name, f.scene);
  }
  // Ground labels of scene-0002, in time order, out of all labels.
  std::vector<fs::path> files;
  std::vector<std::pair<std::int64_t, std::string>> expected;
  for (const auto& [sample, f] : facts) {
    files.push_back(sample + ".png");
    if (f.scene == "scene-0002") expected.emplace_back(f.timestamp, sample + ".png");
  }
  std::sort(expected.begin(), expected.end());
  std::vector<fs::path> want;
  for (const auto& entry : expected) want.push_back(entry.second);
  EXPECT_EQ(source->GroupLabels(files, "scene-0002", /*ground_view=*/true, {}), want);
  EXPECT_THROW(source->GroupLabels(files, "scene-9999", true, {}), std::invalid_argument);
  // A camera label's camera: calibrated_sensor.json's intrinsics, its image.
  std::map<std::string, nlohmann::json> calibration;
  for (const auto& c : Table(*root_, "calibrated_sensor")) calibration[c["token"].get<std::string>()] = c;
  std::size_t looked_up = 0;
  for (const auto& d : Table(*root_, "sample_data")) {
    const std::string token = d["token"].get<std::string>();
    if (!facts.begin()->second.camera_tokens.count(token)) continue;
    ++looked_up;
    const CameraLookup camera = source->FindCamera({token + ".png", token});
    const auto& k = calibration.at(d["calibrated_sensor_token"].get<std::string>())["camera_intrinsic"];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(camera.intrinsics(r, c), k[r][c].get<double>());
    ASSERT_TRUE(camera.image.has_value());
    EXPECT_EQ(*camera.image, *root_ / d["filename"].get<std::string>());
    EXPECT_TRUE(fs::is_regular_file(*camera.image));
    EXPECT_EQ(camera.width_px, d["width"].get<int>());
  }
  EXPECT_EQ(looked_up, 6u);  // the first sample's six cameras
}

TEST(ArgoverseSourceTest, LabelNamesFollowTheImagesOnDisk) {
  const fs::path root = testing::MakeTempDir("source-argoverse");
  ASSERT_EQ(RunBevforge("synth argoverse " + root.string() + " --logs 1 --frames 2 --seed 5"), 0);
  ArgoverseGenerateOptions options;
  options.root = root;
  const std::unique_ptr<DatasetSource> source = MakeArgoverseSource(options);
  const LabelRunOptions run = RunOptions("argoverse", "pon");
  const std::vector<std::string> groups = source->SelectGroups(run);
  // The logs are the folders under the split folders.
  std::set<std::string> folders;
  for (const auto& split : fs::directory_iterator(root))
    if (split.is_directory() && split.path().filename() != "map_files")
      for (const auto& log : fs::directory_iterator(split.path())) folders.insert(log.path().filename().string());
  EXPECT_EQ(std::set<std::string>(groups.begin(), groups.end()), folders);
  GenerateSummary summary;
  source->Open(std::vector<bool>(groups.size(), true), &summary);
  ASSERT_GT(source->num_items(), 0u);
  std::size_t lidar_files = 0;
  for (const std::string& log : folders)
    for (const auto& split : fs::directory_iterator(root))
      if (fs::is_directory(split.path() / log / "lidar"))
        for (const auto& f : fs::directory_iterator(split.path() / log / "lidar"))
          lidar_files += f.path().extension() == ".ply";
  EXPECT_EQ(source->num_items(), lidar_files);
  for (std::size_t i = 0; i < source->num_items(); ++i) {
    const ItemLabels labels = source->ItemLabelsOf(i, /*camera_view=*/true);
    for (const ItemLabel& label : labels.labels) {
      // <split>/<log>/<camera>/<camera>_<ts>: that image exists, and the key
      // is <log>_<camera>_<ts>.
      const std::vector<std::string> parts(label.stem.begin(), label.stem.end());
      ASSERT_EQ(parts.size(), 4u) << label.stem;
      EXPECT_TRUE(fs::is_regular_file(root / (label.stem.string() + ".jpg"))) << label.stem;
      EXPECT_EQ(label.key, parts[1] + "_" + parts[3]);
      EXPECT_EQ(groups[source->ItemGroup(i)], parts[1]);
    }
    EXPECT_EQ(labels.labels.size() + labels.images_missing, 7u);
    const ItemLabels ground = source->ItemLabelsOf(i, /*camera_view=*/false);
    ASSERT_EQ(ground.labels.size(), 1u);
    const fs::path stem = ground.labels[0].stem;
    EXPECT_EQ(stem.filename().string(), ground.labels[0].key);
    const std::string ts = ground.labels[0].key.substr(ground.labels[0].key.rfind('_') + 1);
    EXPECT_TRUE(fs::is_regular_file(root / stem.parent_path() / "lidar" / ("PC_" + ts + ".ply")));
  }
  fs::remove_all(root);
}

}  // namespace
}  // namespace bev::pipeline
