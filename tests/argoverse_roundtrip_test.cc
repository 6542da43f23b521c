// Round trip: `bevforge synth argoverse` writes a dataset; the Argoverse
// readers (lib/dataset/argoverse, which share nothing with the writer) read it
// back and the checks below use only what the files say.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>

#include "dataset/class_tables.h"
#include "core/files.h"
#include "dataset/argoverse/log.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/argoverse/npy.h"
#include "dataset/argoverse/ply.h"
#include "imageio/jpeg.h"
#include "testing/testing.h"

namespace bev {
namespace {

namespace fs = std::filesystem;
using namespace bev::dataset::argoverse;

constexpr int kFrames = 3;

int RunBevforge(const std::string& args) {
  const std::string command = std::string(BEV_BINARY) + " " + args + " > /dev/null";
  return std::system(command.c_str());
}

class ArgoverseRoundTripTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(testing::MakeTempDir("argo-roundtrip"));
    ASSERT_EQ(RunBevforge("synth argoverse " + root_->string() + " --logs 2 --frames " +
                          std::to_string(kFrames) + " --seed 11"),
              0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*root_);
    delete root_;
  }
  static const fs::path& root() { return *root_; }
  static fs::path* root_;
};
fs::path* ArgoverseRoundTripTest::root_ = nullptr;

TEST_F(ArgoverseRoundTripTest, LogsSplitsCitiesAndTimestamps) {
  const std::vector<std::string> train = ListLogIds(root(), "train1");
  const std::vector<std::string> val = ListLogIds(root(), "val");
  ASSERT_EQ(train.size(), 1u);
  ASSERT_EQ(val.size(), 1u);
  std::set<std::string> cities;
  for (const auto& [split, id] : {std::pair{"train1", train[0]}, std::pair{"val", val[0]}}) {
    const Log log = OpenLog(root(), split, id);
    cities.insert(log.city);
    EXPECT_EQ(id.size(), 36u);  // uuid
    EXPECT_EQ(log.calibration.cameras.size(), 9u);
    ASSERT_EQ(log.lidar_timestamps_ns.size(), static_cast<std::size_t>(kFrames));
    for (std::size_t k = 1; k < log.lidar_timestamps_ns.size(); ++k)
      EXPECT_NEAR(static_cast<double>(log.lidar_timestamps_ns[k] - log.lidar_timestamps_ns[k - 1]),
                  1e8, 2e5);  // 10 Hz
    EXPECT_EQ(log.camera_timestamps_ns.size(), 7u);
    std::size_t images = 0;
    int double_gaps = 0;  // where the left-out image was
    for (const auto& [camera, stamps] : log.camera_timestamps_ns) {
      images += stamps.size();
      for (std::size_t j = 1; j < stamps.size(); ++j) {
        const double gap_ns = static_cast<double>(stamps[j] - stamps[j - 1]);
        if (std::abs(gap_ns - 2e9 / 30) < 4e6) {
          ++double_gaps;
          continue;
        }
        EXPECT_NEAR(gap_ns, 1e9 / 30, 4e6) << camera;  // 30 Hz
      }
    }
    EXPECT_EQ(images, 7u * 3 * kFrames - 1);  // one image left out on purpose
    EXPECT_LE(double_gaps, 1);
    for (std::string_view name : kRingCameras) {
      const CameraCalibration* cam = log.calibration.Find(name);
      ASSERT_NE(cam, nullptr);
      EXPECT_NEAR(cam->focal_length_x_px, 1393, 5);
      // Optical axes are horizontal, cameras 1.1 .. 1.7 m ahead and 1.36 m up.
      EXPECT_LT(std::abs(cam->ego_from_camera.linear().col(2).z()), 0.03);
      EXPECT_NEAR(cam->ego_from_camera.translation().z(), 1.37, 0.05);
    }
    EXPECT_NEAR(log.calibration.ego_from_up_lidar.translation().z(), 1.57, 0.05);
  }
  EXPECT_EQ(cities, (std::set<std::string>{"MIA", "PIT"}));
}

TEST_F(ArgoverseRoundTripTest, PosesMoveOnTheGroundPlane) {
  const std::string id = ListLogIds(root(), "train1")[0];
  const Log log = OpenLog(root(), "train1", id);
  Eigen::Vector3d previous = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < log.lidar_timestamps_ns.size(); ++k) {
    const geom::Rigid3 pose = ReadCityFromEgo(
        log.dir() / "poses" /
        ("city_SE3_egovehicle_" + std::to_string(log.lidar_timestamps_ns[k]) + ".json"));
    EXPECT_NEAR(pose.linear()(2, 2), 1.0, 1e-12);  // yaw only
    EXPECT_NEAR(pose.translation().z(), 0.33, 1e-9);
    if (k > 0) {
      const double step_m = (pose.translation() - previous).norm();
      EXPECT_GT(step_m, 0.2);  // urban speeds: 2 .. 30 m/s over 0.1 s
      EXPECT_LT(step_m, 3.0);
    }
    previous = pose.translation();
  }
}

TEST_F(ArgoverseRoundTripTest, PlyAndNpyHeadersLookReal) {
  const std::string id = ListLogIds(root(), "val")[0];
  const Log log = OpenLog(root(), "val", id);
  const fs::path ply =
      log.dir() / "lidar" / ("PC_" + std::to_string(log.lidar_timestamps_ns[0]) + ".ply");
  const std::vector<std::uint8_t> bytes = ReadFileBytes(ply);
  const PlyHeader header = ParsePlyHeader(bytes, ply);
  EXPECT_GT(header.vertex_count, 60000u);  // ~100 k like real sweeps
  EXPECT_LT(header.vertex_count, 140000u);
  const std::string expected_header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " +
      std::to_string(header.vertex_count) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\n"
      "property ushort laser_number\nend_header\n";
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + expected_header.size()), expected_header);
  EXPECT_EQ(bytes.size(), expected_header.size() + 15 * header.vertex_count);
  const LidarSweep sweep = ParsePly(bytes, ply);
  EXPECT_LE(*std::max_element(sweep.laser_number.begin(), sweep.laser_number.end()), 31);

  for (const std::string city : {"MIA_10316", "PIT_10314"}) {
    SCOPED_TRACE(city);
    const fs::path dir = root() / "map_files";
    const NpyArray drivable = NpyArray::Read(dir / (city + "_driveable_area_mat_2019_05_28.npy"));
    EXPECT_EQ(drivable.dtype().descr, "|u1");
    ASSERT_EQ(drivable.shape().size(), 2u);
    EXPECT_GT(drivable.shape()[0], 500);  // 1 m per pixel over a city of 600+ m
    EXPECT_FALSE(drivable.fortran_order());
    // numpy pads the header so the data starts on a 64-byte boundary.
    const std::vector<std::uint8_t> raw = ReadFileBytes(dir / (city + "_driveable_area_mat_2019_05_28.npy"));
    EXPECT_EQ((raw.size() - drivable.data().size()) % 64, 0u);
    std::size_t ones = 0;
    for (const std::uint8_t v : drivable.data()) {
      ASSERT_LE(v, 1);
      ones += v;
    }
    EXPECT_GT(ones, drivable.data().size() / 20);
    EXPECT_LT(ones, drivable.data().size() / 2);
    const NpyArray height = NpyArray::Read(dir / (city + "_ground_height_mat_2019_05_28.npy"));
    EXPECT_EQ(height.dtype().kind, 'f');
    EXPECT_EQ(height.shape(), drivable.shape());
    const Eigen::Matrix3d se2 = ReadSe2Matrix(dir / (city + "_npyimage_to_city_se2_2019_05_28.npy"));
    const double scale = se2.block(0, 0, 2, 2).determinant();
    EXPECT_NEAR(scale, 1.0, 1e-12);  // 1 m per pixel
    const std::string xml = ReadFileText(dir / ("pruned_argoverse_" + city + "_vector_map.xml"));
    EXPECT_NE(xml.find("<ArgoverseVectorMap>"), std::string::npos);
    EXPECT_NE(xml.find("<way lane_id="), std::string::npos);
    EXPECT_NE(xml.find("<nd ref="), std::string::npos);
  }
}

TEST_F(ArgoverseRoundTripTest, ImagesDecodeAtRingSize) {
  const std::string id = ListLogIds(root(), "train1")[0];
  const Log log = OpenLog(root(), "train1", id);
  for (const auto& [camera, stamps] : log.camera_timestamps_ns) {
    const fs::path path = log.dir() / camera / (camera + "_" + std::to_string(stamps[1]) + ".jpg");
    imageio::JpegInfo info;
    const std::vector<std::uint8_t> rgb = imageio::DecodeJpegRgb(ReadFileBytes(path), path, &info);
    EXPECT_EQ(info.width, 1920) << camera;
    EXPECT_EQ(info.height, 1200) << camera;
    EXPECT_EQ(rgb.size(), 1920u * 1200u * 3u);
  }
}

bool InsideBox(const scene::Box& box, const Eigen::Vector3d& p_world, double tolerance_m) {
  const Eigen::Vector3d local = box.world_from_box_rotation.transpose() * (p_world - box.center_world);
  return std::abs(local.x()) <= box.length_m / 2 + tolerance_m &&
         std::abs(local.y()) <= box.width_m / 2 + tolerance_m &&
         std::abs(local.z()) <= box.height_m / 2 + tolerance_m;
}

// Every return within 60 m lies on the ground (city z = 0), in a labelled box,
// or above ground off the drivable area (a building). Boxes stand on the ground.
TEST_F(ArgoverseRoundTripTest, SamplesReadBackWithPointsOnSurfaces) {
  CityMaps maps(root() / "map_files");
  for (const std::string split : {"train1", "val"}) {
    const Log log = OpenLog(root(), split, ListLogIds(root(), split)[0]);
    SampleStats stats;
    std::set<std::string> classes;
    for (const std::int64_t lidar_ns : log.lidar_timestamps_ns) {
      const scene::Sample sample = BuildSample(log, lidar_ns, SampleOptions{}, &maps, &stats);
      ASSERT_NE(sample.raster_map, nullptr);
      const scene::RasterMap& raster = *sample.raster_map;
      for (const scene::Box& box : sample.boxes) {
        classes.insert(box.category);
        EXPECT_NEAR(box.center_world.z(), box.height_m / 2, 1e-6) << box.category;
      }
      int ground = 0, in_box = 0, building = 0, checked = 0;
      const Eigen::Vector3d ego = sample.sweep.world_from_points.translation();
      for (const Eigen::Vector3f& point : sample.sweep.points) {
        const Eigen::Vector3d p = sample.sweep.world_from_points * point.cast<double>();
        if (std::hypot(p.x() - ego.x(), p.y() - ego.y()) > 60) continue;
        ++checked;
        if (std::abs(p.z()) < 1e-3) {
          ++ground;
          continue;
        }
        bool boxed = false;
        for (const scene::Box& box : sample.boxes) boxed = boxed || InsideBox(box, p, 0.01);
        if (boxed) {
          ++in_box;
          continue;
        }
        const Eigen::Vector3d pixel = raster.pixel_from_world * Eigen::Vector3d(p.x(), p.y(), 1);
        const int col = static_cast<int>(std::floor(pixel.x() + 0.5));
        const int row = static_cast<int>(std::floor(pixel.y() + 0.5));
        ASSERT_TRUE(row >= 0 && col >= 0 && row < raster.rows && col < raster.cols);
        ASSERT_GT(p.z(), 0.0) << p.transpose();
        ASSERT_EQ(raster.values[static_cast<std::size_t>(row) * raster.cols + col], 0)
            << "an unexplained return on the road at " << p.transpose();
        ++building;
      }
      EXPECT_GT(ground, checked / 4);
      EXPECT_GT(in_box, 100);
      EXPECT_GT(building, 0);
    }
    EXPECT_EQ(stats.cameras_skipped, 1);
    EXPECT_EQ(stats.cameras_used, 7 * kFrames - 1);
    int mapped = 0;
    for (const std::string& name : classes) mapped += ArgoverseClassIndex(name) >= 0;
    EXPECT_GE(mapped, 3);
  }
}

TEST_F(ArgoverseRoundTripTest, SameSeedSameBytes) {
  const fs::path again = testing::MakeTempDir("argo-roundtrip-again");
  ASSERT_EQ(RunBevforge("synth argoverse " + again.string() + " --logs 2 --frames " +
                        std::to_string(kFrames) + " --seed 11"),
            0);
  std::size_t compared = 0;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(root())) {
    if (!entry.is_regular_file()) continue;
    const fs::path other = again / fs::relative(entry.path(), root());
    ASSERT_TRUE(fs::exists(other)) << other;
    ASSERT_EQ(ReadFileBytes(entry.path()), ReadFileBytes(other)) << entry.path();
    ++compared;
  }
  EXPECT_GT(compared, 100u);
  fs::remove_all(again);
}

}  // namespace
}  // namespace bev
