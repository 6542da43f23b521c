#include "synth/nuscenes_writer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "core/files.h"
#include "imageio/jpeg.h"
#include "synth/json_out.h"
#include "testing/testing.h"

namespace bev::synth {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

const char* const kTables[] = {"attribute", "calibrated_sensor", "category", "ego_pose",
                               "instance", "log", "map", "sample", "sample_annotation",
                               "sample_data", "scene", "sensor", "visibility"};

json Load(const fs::path& path) { return json::parse(ReadFileText(path)); }

// Token -> record, checking 32 lowercase hex (visibility uses "1".."4") and uniqueness.
std::map<std::string, json> Index(const json& table, const std::string& name) {
  std::map<std::string, json> index;
  for (const json& r : table) {
    const std::string token = r.at("token");
    if (name != "visibility") {
      EXPECT_EQ(token.size(), 32u) << name;
      EXPECT_EQ(token.find_first_not_of("0123456789abcdef"), std::string::npos) << name;
    }
    EXPECT_TRUE(index.emplace(token, r).second) << name << " duplicate " << token;
  }
  return index;
}

// prev/next of each record agree, ends are "", every chain is a simple path.
void CheckChains(const std::map<std::string, json>& index, const std::string& name) {
  for (const auto& [token, r] : index) {
    const std::string next = r.at("next"), prev = r.at("prev");
    if (!next.empty()) {
      ASSERT_TRUE(index.count(next)) << name;
      EXPECT_EQ(index.at(next).at("prev"), token) << name;
    }
    if (!prev.empty()) {
      ASSERT_TRUE(index.count(prev)) << name;
      EXPECT_EQ(index.at(prev).at("next"), token) << name;
    }
  }
}

class SmallDatasetTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::MakeTempDir("synth-nuscenes"));
    NuScenesSynthOptions options;
    options.output_dir = *root_;
    options.num_scenes = 2;
    options.samples_per_scene = 4;
    options.seed = 5;
    report_ = new NuScenesSynthReport(WriteNuScenesDataset(options));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
    delete report_;
  }
  static json Table(const std::string& name) { return Load(*root_ / "v1.0-mini" / (name + ".json")); }
  static fs::path* root_;
  static NuScenesSynthReport* report_;
};
fs::path* SmallDatasetTest::root_ = nullptr;
NuScenesSynthReport* SmallDatasetTest::report_ = nullptr;

TEST_F(SmallDatasetTest, EveryForeignKeyResolvesAndChainsAreConsistent) {
  std::map<std::string, std::map<std::string, json>> db;
  for (const char* name : kTables) db[name] = Index(Table(name), name);
  EXPECT_EQ(db["scene"].size(), 2u);
  EXPECT_EQ(db["sample"].size(), 8u);
  EXPECT_EQ(db["sensor"].size(), 7u);
  EXPECT_EQ(db["visibility"].size(), 4u);
  EXPECT_EQ(db["category"].size(), 23u);
  EXPECT_EQ(db["map"].size(), 2u);
  for (const auto& [t, r] : db["scene"]) {
    EXPECT_TRUE(db["log"].count(r.at("log_token")));
    // Walk the sample chain from first to last.
    std::string at = r.at("first_sample_token");
    int n = 1;
    while (db["sample"].at(at).at("next") != "") at = db["sample"].at(at).at("next"), ++n;
    EXPECT_EQ(at, r.at("last_sample_token"));
    EXPECT_EQ(n, r.at("nbr_samples"));
    EXPECT_EQ(db["sample"].at(r.at("first_sample_token")).at("prev"), "");
  }
  for (const auto& [t, r] : db["sample"]) EXPECT_TRUE(db["scene"].count(r.at("scene_token")));
  std::map<std::string, int> key_frames_per_sample;
  // Non-keyframe sweeps per channel: with files / without.
  std::map<std::string, std::pair<int, int>> sweeps_per_channel;
  for (const auto& [t, r] : db["sample_data"]) {
    ASSERT_TRUE(db["sample"].count(r.at("sample_token")));
    ASSERT_TRUE(db["ego_pose"].count(r.at("ego_pose_token")));
    ASSERT_TRUE(db["calibrated_sensor"].count(r.at("calibrated_sensor_token")));
    EXPECT_EQ(db["ego_pose"].at(r.at("ego_pose_token")).at("timestamp"), r.at("timestamp"));
    EXPECT_EQ(db["ego_pose"].at(r.at("ego_pose_token")).at("translation")[2], 0.0);
    const std::string filename = r.at("filename");
    const bool exists = fs::exists(*root_ / filename);
    if (r.at("is_key_frame").get<bool>()) {
      EXPECT_TRUE(exists) << filename;
      EXPECT_EQ(filename.rfind("samples/", 0), 0u) << filename;
      ++key_frames_per_sample[r.at("sample_token")];
    } else {
      EXPECT_EQ(filename.rfind("sweeps/", 0), 0u) << filename;
      const std::string channel = filename.substr(7, filename.find('/', 7) - 7);
      (exists ? sweeps_per_channel[channel].first : sweeps_per_channel[channel].second) += 1;
    }
  }
  for (const auto& [t, n] : key_frames_per_sample) EXPECT_EQ(n, 7);
  // 2 scenes x 3 intervals: LIDAR_TOP at 20 Hz has 9 sweeps per interval, the
  // last with a file (sweep_files = 1: 50 ms before the keyframe); cameras at
  // 12 Hz have 5, none with a file (the last is 83 ms before).
  ASSERT_EQ(sweeps_per_channel.size(), 7u);
  EXPECT_EQ(sweeps_per_channel["LIDAR_TOP"], std::make_pair(2 * 3 * 1, 2 * 3 * 8));
  for (const char* camera : {"CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_BACK_LEFT",
                             "CAM_BACK_RIGHT", "CAM_BACK"})
    EXPECT_EQ(sweeps_per_channel[camera], std::make_pair(0, 2 * 3 * 5)) << camera;
  // LiDAR sweeps 50 ms apart along each chain, keyframes included.
  for (const auto& [t, r] : db["sample_data"]) {
    const std::string filename = r.at("filename");
    if (filename.find("/LIDAR_TOP/") == std::string::npos || r.at("next") == "") continue;
    const std::int64_t gap = db["sample_data"].at(r.at("next")).at("timestamp").get<std::int64_t>() -
                             r.at("timestamp").get<std::int64_t>();
    EXPECT_NEAR(static_cast<double>(gap), 50000.0, 500.0) << filename;
  }
  for (const auto& [t, r] : db["calibrated_sensor"]) EXPECT_TRUE(db["sensor"].count(r.at("sensor_token")));
  for (const auto& [t, r] : db["map"])
    for (const json& log : r.at("log_tokens")) EXPECT_TRUE(db["log"].count(log));
  for (const auto& [t, r] : db["sample_annotation"]) {
    EXPECT_TRUE(db["sample"].count(r.at("sample_token")));
    EXPECT_TRUE(db["instance"].count(r.at("instance_token")));
    EXPECT_TRUE(db["visibility"].count(r.at("visibility_token")));
    for (const json& a : r.at("attribute_tokens")) EXPECT_TRUE(db["attribute"].count(a));
    // Yaw-only rotation.
    EXPECT_EQ(r.at("rotation")[1], 0.0);
    EXPECT_EQ(r.at("rotation")[2], 0.0);
  }
  for (const auto& [t, r] : db["instance"]) {
    EXPECT_TRUE(db["category"].count(r.at("category_token")));
    std::string at = r.at("first_annotation_token");
    int n = 1;
    while (db["sample_annotation"].at(at).at("next") != "") at = db["sample_annotation"].at(at).at("next"), ++n;
    EXPECT_EQ(at, r.at("last_annotation_token"));
    EXPECT_EQ(n, r.at("nbr_annotations"));
  }
  CheckChains(db["sample"], "sample");
  CheckChains(db["sample_data"], "sample_data");
  CheckChains(db["sample_annotation"], "sample_annotation");
  EXPECT_GT(db["sample_annotation"].size(), 8u * 10u);
  EXPECT_EQ(report_->annotations, static_cast<std::int64_t>(db["sample_annotation"].size()));
}

TEST_F(SmallDatasetTest, CamerasAreMountedLikeNuScenesAndFireTensOfMsApart) {
  const json sensors = Table("sensor"), calib = Table("calibrated_sensor"), data = Table("sample_data");
  std::map<std::string, std::string> channel_of_sensor, channel_of_calib;
  for (const json& s : sensors) channel_of_sensor[s.at("token")] = s.at("channel");
  std::map<std::string, double> yaw_deg;
  for (const json& c : calib) {
    const std::string channel = channel_of_sensor.at(c.at("sensor_token"));
    channel_of_calib[c.at("token")] = channel;
    const auto q = c.at("rotation").get<std::vector<double>>();
    const Eigen::Matrix3d r = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
    if (channel.rfind("CAM", 0) == 0) {
      const Eigen::Vector3d optical_axis = r.col(2);  // camera z in the ego frame
      yaw_deg[channel] = std::atan2(optical_axis.y(), optical_axis.x()) * 180 / M_PI;
      EXPECT_NEAR(optical_axis.z(), 0.0, 0.01);
      EXPECT_NEAR(r.col(1).z(), -1.0, 1e-3);  // y points down
      const double f = c.at("camera_intrinsic")[0][0];
      EXPECT_NEAR(f, channel == "CAM_BACK" ? 809 : 1266, 12) << channel;
    } else {
      EXPECT_TRUE(c.at("camera_intrinsic").empty());
      EXPECT_NEAR(c.at("translation")[2].get<double>(), 1.84, 0.02);
    }
  }
  EXPECT_NEAR(yaw_deg.at("CAM_FRONT"), 0, 0.5);
  EXPECT_NEAR(yaw_deg.at("CAM_FRONT_LEFT"), 55, 0.5);
  EXPECT_NEAR(yaw_deg.at("CAM_FRONT_RIGHT"), -55, 0.5);
  EXPECT_NEAR(yaw_deg.at("CAM_BACK_LEFT"), 110, 0.5);
  EXPECT_NEAR(yaw_deg.at("CAM_BACK_RIGHT"), -110, 0.5);
  EXPECT_NEAR(std::abs(yaw_deg.at("CAM_BACK")), 180, 0.5);
  // Per sample: cameras 0.5-45 ms before the lidar, all at different times.
  std::map<std::string, std::map<std::string, std::int64_t>> times;
  for (const json& d : data) times[d.at("sample_token")][channel_of_calib.at(d.at("calibrated_sensor_token"))] = d.at("timestamp");
  for (const auto& [sample, by_channel] : times) {
    std::set<std::int64_t> distinct;
    for (const auto& [channel, t] : by_channel) {
      distinct.insert(t);
      if (channel == "LIDAR_TOP") continue;
      const std::int64_t dt = by_channel.at("LIDAR_TOP") - t;
      EXPECT_GT(dt, 0);
      EXPECT_LT(dt, 45000);
    }
    EXPECT_EQ(distinct.size(), 7u);
  }
}

TEST_F(SmallDatasetTest, BlobsAreValidAndNumLidarPtsCountsPointsInsideTheBox) {
  const json data = Table("sample_data"), calib = Table("calibrated_sensor"), ego = Table("ego_pose"),
             anns = Table("sample_annotation");
  std::map<std::string, json> calib_by, ego_by;
  for (const json& c : calib) calib_by[c.at("token")] = c;
  for (const json& e : ego) ego_by[e.at("token")] = e;
  auto pose = [](const json& r) {
    const auto q = r.at("rotation").get<std::vector<double>>();
    const auto t = r.at("translation").get<std::vector<double>>();
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
    p.translation() = Eigen::Vector3d(t[0], t[1], t[2]);
    return p;
  };
  int checked = 0, with_points = 0, ground = 0, total_points = 0, sweep_files = 0;
  for (const json& d : data) {
    const fs::path file = *root_ / d.at("filename").get<std::string>();
    const bool key_frame = d.at("is_key_frame").get<bool>();
    if (!key_frame && !fs::exists(file)) continue;  // sweep_files: only the last ones
    sweep_files += key_frame ? 0 : 1;
    const std::vector<std::uint8_t> bytes = ReadFileBytes(file);
    if (d.at("fileformat") == "jpg") {
      const imageio::JpegInfo info = imageio::ReadJpegInfo(bytes, file.string());
      EXPECT_EQ(info.width, 1600);
      EXPECT_EQ(info.height, 900);
      EXPECT_EQ(d.at("width"), 1600);
      continue;
    }
    ASSERT_EQ(bytes.size() % 20, 0u);
    const std::size_t n = bytes.size() / 20;
    EXPECT_GT(n, 20000u);
    std::vector<float> xyzir(n * 5);
    std::memcpy(xyzir.data(), bytes.data(), bytes.size());
    const Eigen::Isometry3d global_from_lidar =
        pose(ego_by.at(d.at("ego_pose_token"))) * pose(calib_by.at(d.at("calibrated_sensor_token")));
    std::vector<Eigen::Vector3d> points;
    for (std::size_t i = 0; i < n; ++i) {
      points.push_back(global_from_lidar *
                       Eigen::Vector3d(xyzir[5 * i], xyzir[5 * i + 1], xyzir[5 * i + 2]));
      ground += std::abs(points.back().z()) < 1e-3 ? 1 : 0;
      EXPECT_GE(xyzir[5 * i + 4], 0.0f);
      EXPECT_LT(xyzir[5 * i + 4], 32.0f);
    }
    total_points += static_cast<int>(n);
    // Annotations are at keyframe times; a sweep's objects have moved.
    if (!key_frame) continue;
    // The devkit's points_in_box: size is [w, l, h], box x is the length axis.
    for (const json& a : anns) {
      if (a.at("sample_token") != d.at("sample_token")) continue;
      const Eigen::Isometry3d global_from_box = pose(a);
      const auto size = a.at("size").get<std::vector<double>>();
      int inside = 0;
      for (const Eigen::Vector3d& p : points) {
        const Eigen::Vector3d local = global_from_box.inverse() * p;
        inside += std::abs(local.x()) <= size[1] / 2 && std::abs(local.y()) <= size[0] / 2 &&
                  std::abs(local.z()) <= size[2] / 2;
      }
      EXPECT_EQ(inside, a.at("num_lidar_pts").get<int>()) << a.at("token");
      with_points += inside > 0 ? 1 : 0;
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
  EXPECT_GT(with_points, 20);
  EXPECT_GT(ground, total_points / 3);  // most returns are road and pavement
  EXPECT_EQ(sweep_files, 2 * 3 * 1);  // per interval: 1 LiDAR sweep
}

TEST_F(SmallDatasetTest, MapExpansionHoldsTheTruthPolygonsAndResolves) {
  const json truth = Load(*root_ / "synth-truth.json");
  for (const json& location : truth.at("locations")) {
    const std::string name = location.at("location");
    const json map = Load(*root_ / "maps" / "expansion" / (name + ".json"));
    EXPECT_EQ(map.at("version"), "1.3");
    std::set<std::string> nodes, polygons;
    for (const json& n : map.at("node")) nodes.insert(n.at("token").get<std::string>());
    for (const json& p : map.at("polygon")) {
      polygons.insert(p.at("token").get<std::string>());
      for (const json& t : p.at("exterior_node_tokens")) EXPECT_TRUE(nodes.count(t));
      for (const json& h : p.at("holes"))
        for (const json& t : h.at("node_tokens")) EXPECT_TRUE(nodes.count(t));
    }
    std::map<std::string, std::size_t> truth_count;
    for (const json& f : location.at("features")) ++truth_count[f.at("layer")];
    std::size_t drivable = 0;
    for (const json& r : map.at("drivable_area"))
      for (const json& p : r.at("polygon_tokens")) {
        EXPECT_TRUE(polygons.count(p));
        ++drivable;
      }
    EXPECT_EQ(drivable, truth_count["drivable_area"]);
    for (const char* layer : {"ped_crossing", "walkway", "carpark_area"}) {
      EXPECT_EQ(map.at(layer).size(), truth_count[layer]) << layer;
      for (const json& r : map.at(layer)) EXPECT_TRUE(polygons.count(r.at("polygon_token")));
    }
  }
}

std::map<std::string, std::string> ReadTree(const fs::path& root) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(root))
    if (entry.is_regular_file()) files[fs::relative(entry.path(), root).string()] = ReadFileText(entry.path());
  return files;
}

TEST(NuScenesWriterTest, SameSeedGivesByteIdenticalFilesAndMetadataOnlyHasSweeps) {
  NuScenesSynthOptions options;
  options.num_scenes = 7;
  options.samples_per_scene = 3;
  options.metadata_only = true;
  options.map_version = "1.0";
  options.seed = 9;
  const fs::path a = testing::MakeTempDir("synth-a"), b = testing::MakeTempDir("synth-b"),
                 c = testing::MakeTempDir("synth-c");
  options.output_dir = a;
  WriteNuScenesDataset(options);
  options.output_dir = b;
  WriteNuScenesDataset(options);
  options.output_dir = c;
  options.seed = 10;
  WriteNuScenesDataset(options);
  const auto files_a = ReadTree(a), files_b = ReadTree(b), files_c = ReadTree(c);
  EXPECT_EQ(files_a.size(), 13u + 2u + 1u);  // tables, 2 map expansions, truth
  EXPECT_TRUE(files_a == files_b);
  EXPECT_NE(files_a.at("v1.0-mini/sample.json"), files_c.at("v1.0-mini/sample.json"));
  EXPECT_FALSE(fs::exists(a / "samples"));

  const json map = Load(a / "maps/expansion/boston-seaport.json");
  EXPECT_FALSE(map.contains("version"));
  const json data = json::parse(files_a.at("v1.0-mini/sample_data.json"));
  const json sensors = json::parse(files_a.at("v1.0-mini/sensor.json"));
  EXPECT_EQ(sensors.size(), 12u);  // + 5 radars
  int sweeps = 0;
  for (const json& d : data) sweeps += d.at("is_key_frame").get<bool>() ? 0 : 1;
  // Per scene of 3 keyframes: 2 intervals x (6 cameras x 5 + lidar 9 + 5 radars x 5).
  EXPECT_EQ(sweeps, 7 * 2 * (6 * 5 + 9 + 5 * 5));
  bool rain = false, night = false;
  for (const json& s : json::parse(files_a.at("v1.0-mini/scene.json"))) {
    const std::string d = s.at("description");
    rain |= d.find("rain") != std::string::npos;
    night |= d.find("Night") != std::string::npos;
  }
  EXPECT_TRUE(rain);
  EXPECT_TRUE(night);
  for (const fs::path& p : {a, b, c}) fs::remove_all(p);
}

TEST(NuScenesWriterTest, BlobsAreByteIdenticalForTheSameSeed) {
  NuScenesSynthOptions options;
  options.num_scenes = 1;
  options.samples_per_scene = 2;
  options.seed = 4;
  options.sweep_files = 2;  // camera sweep images too
  const fs::path a = testing::MakeTempDir("synth-blobs-a"), b = testing::MakeTempDir("synth-blobs-b");
  options.output_dir = a;
  const NuScenesSynthReport report = WriteNuScenesDataset(options);
  options.output_dir = b;
  WriteNuScenesDataset(options);
  const auto files_a = ReadTree(a), files_b = ReadTree(b);
  // 13 tables, 2 map expansions, 2 prior pngs, truth, 2 x (6 images + 1 sweep)
  // keyframes, and in the one interval 2 LiDAR sweeps and one image per camera.
  EXPECT_EQ(files_a.size(), 13u + 2u + 2u + 1u + 14u + 8u);
  EXPECT_EQ(report.files, static_cast<std::int64_t>(files_a.size()));
  EXPECT_TRUE(files_a == files_b);
  for (const fs::path& p : {a, b}) fs::remove_all(p);
}

TEST(JsonOutTest, FloatsAreWrittenLikePythonRepr) {
  auto repr = [](double v) {
    std::string s;
    AppendPythonFloat(v, &s);
    return s;
  };
  EXPECT_EQ(repr(0.0), "0.0");
  EXPECT_EQ(repr(1.0), "1.0");
  EXPECT_EQ(repr(-2.5), "-2.5");
  EXPECT_EQ(repr(411.30392), "411.30392");
  EXPECT_EQ(repr(1532402927647951.0), "1532402927647951.0");
  EXPECT_EQ(repr(0.0001), "0.0001");
  EXPECT_EQ(repr(0.00001), "1e-05");
  EXPECT_EQ(repr(-1.5e-7), "-1.5e-07");
  EXPECT_EQ(repr(1e16), "1e+16");
  EXPECT_EQ(repr(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(repr(0.707795511916431), "0.707795511916431");
}

}  // namespace
}  // namespace bev::synth
