// The prev chain of LIDAR_TOP sweeps and the keep/drop rules for sweeps,
// on a temp copy of the real fixture extended with hand-written sweeps.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"
#include "testing/testing.h"

namespace bev::dataset::nuscenes {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr char kVersion[] = "v1.0-mini";
constexpr char kLidarKeyframe[] = "9d9bf11fb0e144c8b446d54a8a00184f";
constexpr char kSweep1[] = "5e000000000000000000000000000001";
constexpr char kSweep2[] = "5e000000000000000000000000000002";
constexpr char kCameraSweep[] = "5e000000000000000000000000000003";

json Read(const fs::path& path) {
  std::ifstream in(path);
  return json::parse(in);
}

void Write(const fs::path& path, const json& value) {
  std::ofstream(path, std::ios::trunc) << value.dump(0);
}

// Fixture tables + the keyframe .pcd.bin, plus: two LIDAR_TOP sweeps before
// the keyframe (sweep 1 has a 3-point file, sweep 2's file is absent), each
// with an ego pose of identity rotation at (100, 200, 0) / (90, 190, 0); and
// one non-keyframe CAM_FRONT image.
fs::path MakeRootWithSweeps(const fs::path& fixture) {
  const fs::path root = testing::MakeTempDir("nusc-sweeps");
  fs::create_directories(root / kVersion);
  for (const auto& entry : fs::directory_iterator(fixture / kVersion))
    fs::copy_file(entry.path(), root / kVersion / entry.path().filename());
  fs::create_directories(root / "samples" / "LIDAR_TOP");
  for (const auto& entry : fs::directory_iterator(fixture / "samples" / "LIDAR_TOP"))
    fs::copy_file(entry.path(), root / "samples" / "LIDAR_TOP" / entry.path().filename());
  for (const auto& entry : fs::directory_iterator(root / kVersion))
    fs::permissions(entry.path(), fs::perms::owner_read | fs::perms::owner_write);

  json data = Read(root / kVersion / "sample_data.json");
  json poses = Read(root / kVersion / "ego_pose.json");
  json lidar_key;
  json camera_key;
  for (json& record : data) {
    if (record["token"] == kLidarKeyframe) {
      record["prev"] = kSweep1;
      lidar_key = record;
    }
    if (record["filename"].get<std::string>().find("CAM_FRONT/") != std::string::npos)
      camera_key = record;
  }
  const auto sweep = [&](const char* token, const char* prev, const char* next, double x,
                         double y, std::int64_t timestamp_us) {
    json record = lidar_key;
    record["token"] = token;
    record["ego_pose_token"] = token;
    record["prev"] = prev;
    record["next"] = next;
    record["is_key_frame"] = false;
    record["timestamp"] = timestamp_us;
    record["filename"] = std::string("sweeps/LIDAR_TOP/") + token + ".pcd.bin";
    data.push_back(record);
    poses.push_back({{"token", token},
                     {"timestamp", timestamp_us},
                     {"rotation", {1.0, 0.0, 0.0, 0.0}},
                     {"translation", {x, y, 0.0}}});
  };
  sweep(kSweep1, kSweep2, kLidarKeyframe, 100, 200, 1532402927600000);
  sweep(kSweep2, "", kSweep1, 90, 190, 1532402927550000);
  json camera = camera_key;
  camera["token"] = kCameraSweep;
  camera["is_key_frame"] = false;
  camera["prev"] = "";
  camera["next"] = "";
  camera["filename"] = "sweeps/CAM_FRONT/x.jpg";
  data.push_back(camera);
  Write(root / kVersion / "sample_data.json", data);
  Write(root / kVersion / "ego_pose.json", poses);

  fs::create_directories(root / "sweeps" / "LIDAR_TOP");
  const std::vector<float> points = {1, 2, 3, 10, 0, 4, 5, 6, 20, 1, 7, 8, 9, 30, 2};
  std::ofstream(root / "sweeps" / "LIDAR_TOP" / (std::string(kSweep1) + ".pcd.bin"),
                std::ios::binary)
      .write(reinterpret_cast<const char*>(points.data()),
             static_cast<std::streamsize>(points.size() * sizeof(float)));
  return root;
}

TEST(NuScenesSweepsTest, PreviousSweepsFollowThePrevChainUntilAFileIsAbsent) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = MakeRootWithSweeps(fixture);
  const Tables tables = LoadTables(root, kVersion);
  SampleOptions options;
  options.cameras = {};
  options.lidar_sweeps = 3;
  const scene::Sample sample = BuildSample(tables, 0, options);
  EXPECT_EQ(sample.sweep.points.size(), 34688u);
  ASSERT_EQ(sample.previous_sweeps.size(), 1u);  // sweep 2's file is absent
  const scene::Sweep& sweep = sample.previous_sweeps[0];
  ASSERT_EQ(sweep.points.size(), 3u);
  EXPECT_EQ(sweep.points[2], Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(sweep.timestamp, 1532402927600000);
  // global_from_ego is a pure shift by (100, 200, 0); ego_from_lidar is the
  // fixture's LIDAR_TOP calibration, translation (0.943713, 0, 1.84023).
  EXPECT_LT((sweep.world_from_points.translation() - Eigen::Vector3d(100.943713, 200, 1.84023))
                .norm(), 1e-9);
  // ... and its rotation is the calibration's alone (LIDAR_TOP, w x y z).
  const Eigen::Matrix3d ego_from_lidar =
      Eigen::Quaterniond(0.707795511916431, -0.006492241857679735, 0.010646214602139879,
                         -0.7063073142912114).normalized().toRotationMatrix();
  EXPECT_LT((sweep.world_from_points.linear() - ego_from_lidar).norm(), 1e-12);

  options.load_points = false;  // metadata: both sweeps, no files needed
  const scene::Sample metadata = BuildSample(tables, 0, options);
  ASSERT_EQ(metadata.previous_sweeps.size(), 2u);
  EXPECT_EQ(metadata.previous_sweeps[1].timestamp, 1532402927550000);
  EXPECT_LT((metadata.previous_sweeps[1].world_from_points.translation() -
             Eigen::Vector3d(90.943713, 190, 1.84023)).norm(), 1e-9);
  options.lidar_sweeps = 1;
  EXPECT_EQ(BuildSample(tables, 0, options).previous_sweeps.size(), 1u);
}

TEST(NuScenesSweepsTest, CameraSweepsAreDroppedUnlessAsked) {
  BEV_REQUIRE_FIXTURE(fixture, "nuscenes-real-sample");
  const fs::path root = MakeRootWithSweeps(fixture);
  const Tables tables = LoadTables(root, kVersion);
  EXPECT_EQ(tables.sample_data.size(), 9u);  // 7 keyframes + 2 lidar sweeps
  LoadOptions options;
  options.keep_camera_sweeps = true;
  const Tables with_cameras = LoadTables(root, kVersion, options);
  ASSERT_EQ(with_cameras.sample_data.size(), 10u);
  // A non-keyframe image never replaces the keyframe camera of its sample.
  const Index front = with_cameras.SampleDataOf(0, "CAM_FRONT");
  EXPECT_EQ(with_cameras.sample_data[front].token.Hex(), "e3d495d4ac534d54b321f50006683844");
}

}  // namespace
}  // namespace bev::dataset::nuscenes
