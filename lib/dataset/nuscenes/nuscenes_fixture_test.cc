// Real nuScenes keyframe (scene-0061): tables, poses and boxes checked against
// mmdet3d's own numbers for the same keyframe and against the real LiDAR sweep.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <iterator>
#include <numbers>
#include <regex>

#include "dataset/class_tables.h"
#include "core/input_error.h"
#include "dataset/nuscenes/sample_builder.h"
#include "dataset/nuscenes/tables.h"
#include "testing/testing.h"

namespace bev::dataset::nuscenes {
namespace {

using nlohmann::json;

constexpr char kRoot[] = "nuscenes-real-sample";
constexpr char kReference[] = "nuscenes-real-sample.mmdet3d-reference.json";

Eigen::Matrix4d Matrix4(const json& rows) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = rows.at(r).at(c).get<double>();
  return m;
}

// The reference was written by Python's json, which spells missing
// velocities NaN; JSON has no NaN, so read those as null.
json ReadReference(const std::filesystem::path& path) {
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return json::parse(std::regex_replace(text, std::regex(R"(\bNaN\b)"), "null"));
}

// Wraps an angle to (-pi, pi].
double WrapAngle(double rad) {
  while (rad > std::numbers::pi) rad -= 2 * std::numbers::pi;
  while (rad <= -std::numbers::pi) rad += 2 * std::numbers::pi;
  return rad;
}

TEST(NuScenesFixtureTest, LoadsTheTablesOfOneKeyframe) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  const Tables tables = LoadTables(root, "v1.0-mini");
  ASSERT_EQ(tables.scenes.size(), 1u);
  EXPECT_EQ(tables.scenes[0].name, "scene-0061");
  ASSERT_EQ(tables.scenes[0].samples.size(), 1u);
  ASSERT_EQ(tables.samples.size(), 1u);
  EXPECT_EQ(tables.samples[0].token.Hex(), "ca9a282c9e77460f8360f564131a8af5");
  EXPECT_EQ(tables.sample_data.size(), 7u);  // 6 cameras + LIDAR_TOP
  EXPECT_EQ(tables.annotations.size(), 69u);
  EXPECT_EQ(tables.samples[0].annotations.size(), 69u);
  EXPECT_EQ(tables.logs.at(tables.scenes[0].log).location, "singapore-onenorth");
  EXPECT_EQ(tables.selected_scenes, std::vector<Index>{0});
  // anns[0] and anns[18] are published devkit records (fixture README).
  const Annotation& pedestrian = tables.annotations[tables.samples[0].annotations[0]];
  EXPECT_EQ(pedestrian.token.Hex(), "ef63a697930c4b20a6b9791f423351da");
  EXPECT_EQ(tables.categories[pedestrian.category].name, "human.pedestrian.adult");
  EXPECT_EQ(pedestrian.num_lidar_pts, 1);
  EXPECT_EQ(pedestrian.visibility_bin, 1);
  const Annotation& truck = tables.annotations[tables.samples[0].annotations[18]];
  EXPECT_EQ(truck.token.Hex(), "83d881a6b3d94ef3a3bc3b585cc514f8");
  EXPECT_EQ(truck.num_lidar_pts, 495);
  EXPECT_EQ(truck.visibility_bin, 4);
}

TEST(NuScenesFixtureTest, SceneFilterSelectsByNameAndRejectsUnknownNames) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  LoadOptions options;
  options.scene_names = {"scene-0061"};
  EXPECT_EQ(LoadTables(root, "v1.0-mini", options).annotations.size(), 69u);
  options.scene_names = {"scene-9999"};
  EXPECT_THROW(LoadTables(root, "v1.0-mini", options), InputError);
}

TEST(NuScenesFixtureTest, CameraAndLidarPosesMatchMmdet3d) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  BEV_REQUIRE_FIXTURE(reference_path, kReference);
  const json reference = ReadReference(reference_path);
  const Tables tables = LoadTables(root, "v1.0-mini");
  const scene::Sample sample = BuildSample(tables, 0, SampleOptions{});

  EXPECT_EQ(sample.dataset, "nuscenes");
  EXPECT_EQ(sample.group, "scene-0061");
  EXPECT_EQ(sample.token, "ca9a282c9e77460f8360f564131a8af5");
  EXPECT_EQ(sample.location, "singapore-onenorth");
  EXPECT_EQ(sample.sweep.points.size(), 34688u);
  EXPECT_TRUE(sample.previous_sweeps.empty());

  const std::vector<std::string> order = {"CAM_FRONT",      "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT",
                                          "CAM_BACK_LEFT",  "CAM_BACK_RIGHT", "CAM_BACK"};
  ASSERT_EQ(sample.cameras.size(), 6u);
  for (std::size_t i = 0; i < order.size(); ++i) {
    const scene::Camera& camera = sample.cameras[i];
    SCOPED_TRACE(camera.channel);
    EXPECT_EQ(camera.channel, order[i]);
    const json& ref = reference.at("cameras").at(camera.channel);
    EXPECT_EQ(camera.key, ref.at("sample_data_token").get<std::string>());
    EXPECT_EQ(camera.width_px, 1600);
    EXPECT_EQ(camera.height_px, 900);
    EXPECT_EQ(camera.image_path.rfind("samples/" + camera.channel + "/", 0), 0u);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(camera.intrinsics(r, c), ref.at("cam2img").at(r).at(c).get<double>(), 1e-9);
    // mmdet3d built lidar2cam through each camera's own ego pose.
    const Eigen::Matrix4d camera_from_lidar =
        (camera.world_from_camera.inverse() * sample.sweep.world_from_points).matrix();
    const Eigen::Matrix4d expected = Matrix4(ref.at("lidar2cam_float32"));
    EXPECT_LT((camera_from_lidar - expected).cwiseAbs().maxCoeff(), 1e-4)
        << camera_from_lidar << "\nvs\n" << expected;
  }

  // The lidar's own chain: ego2global (lidar time) * lidar2ego.
  const Eigen::Matrix4d world_from_lidar = Matrix4(reference.at("ego2global_lidar_float32")) *
                                           Matrix4(reference.at("lidar2ego_float32"));
  const Eigen::Matrix4d ours = sample.sweep.world_from_points.matrix();
  EXPECT_LT((ours.topLeftCorner<3, 3>() - world_from_lidar.topLeftCorner<3, 3>())
                .cwiseAbs().maxCoeff(), 1e-6);
  // float32 at ~1200 m resolves 1.2e-4 m.
  EXPECT_LT((ours.topRightCorner<3, 1>() - world_from_lidar.topRightCorner<3, 1>())
                .cwiseAbs().maxCoeff(), 5e-4);
}

TEST(NuScenesFixtureTest, BoxesMatchMmdet3dInTheLidarFrame) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  BEV_REQUIRE_FIXTURE(reference_path, kReference);
  const json reference = ReadReference(reference_path);
  std::map<std::string, json> by_token;
  for (const json& ann : reference.at("annotations")) by_token[ann.at("token")] = ann;

  const Tables tables = LoadTables(root, "v1.0-mini");
  SampleOptions options;
  options.load_points = false;
  const scene::Sample sample = BuildSample(tables, 0, options);
  ASSERT_EQ(sample.boxes.size(), 69u);
  const geom::Rigid3 lidar_from_world = sample.sweep.world_from_points.inverse();
  int unmapped = 0;
  for (std::size_t i = 0; i < sample.boxes.size(); ++i) {
    const scene::Box& box = sample.boxes[i];
    const std::string token = tables.annotations[tables.samples[0].annotations[i]].token.Hex();
    SCOPED_TRACE(token);
    ASSERT_EQ(by_token.count(token), 1u);
    const json& ref = by_token[token];
    const std::vector<double> xyz_lwh_yaw = ref.at("lidar_bbox_3d_xyz_lwh_yaw");
    // mmdet3d label names are the same 10 class names as ours.
    const int expected_class = ref.at("mmdet3d_label").is_null()
                                   ? -1
                                   : kNuScenesClasses.IndexOf(ref.at("mmdet3d_label").get<std::string>());
    EXPECT_EQ(box.class_index, expected_class);
    unmapped += box.class_index < 0;

    const Eigen::Vector3d center = lidar_from_world * box.center_world;
    EXPECT_NEAR(center.x(), xyz_lwh_yaw[0], 1e-4);
    EXPECT_NEAR(center.y(), xyz_lwh_yaw[1], 1e-4);
    EXPECT_NEAR(center.z(), xyz_lwh_yaw[2], 1e-4);
    EXPECT_DOUBLE_EQ(box.length_m, xyz_lwh_yaw[3]);
    EXPECT_DOUBLE_EQ(box.width_m, xyz_lwh_yaw[4]);
    EXPECT_DOUBLE_EQ(box.height_m, xyz_lwh_yaw[5]);
    // mmdet3d's yaw is pyquaternion's yaw_pitch_roll[0] of the lidar-frame
    // rotation, atan2(2(wz - xy), 1 - 2(y^2 + z^2)): with the frame's small
    // tilt it differs from the heading of the length axis by ~5e-4 rad.
    const Eigen::Quaterniond q(lidar_from_world.linear() * box.world_from_box_rotation);
    const double yaw = std::atan2(2 * (q.w() * q.z() - q.x() * q.y()),
                                  1 - 2 * (q.y() * q.y() + q.z() * q.z()));
    EXPECT_NEAR(WrapAngle(yaw - xyz_lwh_yaw[6]), 0.0, 1e-6);
  }
  EXPECT_EQ(unmapped, 1);  // the pushable_pullable dolly, anns[59]
  EXPECT_EQ(sample.boxes[59].category, "movable_object.pushable_pullable");
}

TEST(NuScenesFixtureTest, LidarPointsInsideEachBoxEqualNumLidarPts) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  const Tables tables = LoadTables(root, "v1.0-mini");
  const scene::Sample sample = BuildSample(tables, 0, SampleOptions{});
  std::vector<Eigen::Vector3d> world_points;
  for (const Eigen::Vector3f& p : sample.sweep.points)
    world_points.push_back(sample.sweep.world_from_points * p.cast<double>());
  int matches = 0;
  for (const scene::Box& box : sample.boxes) {
    // Box frame: x along length, y along width, z up; closed bounds as the
    // devkit's points_in_box.
    const Eigen::Matrix3d box_from_world = box.world_from_box_rotation.transpose();
    int inside = 0;
    for (const Eigen::Vector3d& p : world_points) {
      const Eigen::Vector3d q = box_from_world * (p - box.center_world);
      inside += std::abs(q.x()) <= box.length_m / 2 && std::abs(q.y()) <= box.width_m / 2 &&
                std::abs(q.z()) <= box.height_m / 2;
    }
    EXPECT_EQ(inside, box.num_lidar_points) << box.category;
    matches += inside == box.num_lidar_points;
  }
  EXPECT_EQ(matches, 69);
}

TEST(NuScenesFixtureTest, CameraFilterKeepsCanonicalOrder) {
  BEV_REQUIRE_FIXTURE(root, kRoot);
  const Tables tables = LoadTables(root, "v1.0-mini");
  SampleOptions options;
  options.load_points = false;
  options.cameras = {"CAM_BACK", "CAM_FRONT"};
  const scene::Sample sample = BuildSample(tables, 0, options);
  ASSERT_EQ(sample.cameras.size(), 2u);
  EXPECT_EQ(sample.cameras[0].channel, "CAM_FRONT");
  EXPECT_EQ(sample.cameras[1].channel, "CAM_BACK");
  EXPECT_TRUE(sample.sweep.points.empty());
  options.cameras = {"CAM_SIDE"};
  EXPECT_THROW(BuildSample(tables, 0, options), std::invalid_argument);
}

}  // namespace
}  // namespace bev::dataset::nuscenes
