#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "dataset/class_tables.h"
#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/calibration.h"
#include "dataset/argoverse/log.h"
#include "dataset/argoverse/log_files.h"
#include "dataset/argoverse/npy.h"
#include "dataset/argoverse/ply.h"
#include "testing/testing.h"

namespace bev::dataset::argoverse {
namespace {

namespace fs = std::filesystem;

constexpr char kLog[] = "d60558d2-d1aa-34ee-a902-e061e346e02a";
constexpr std::int64_t kSweepNs = 315971347819783000;

std::string FixtureLog() { return std::string("argoverse-real-sweep/") + kLog; }

std::vector<std::uint8_t> Bytes(const std::string& text) { return {text.begin(), text.end()}; }

template <typename T>
void Append(std::vector<std::uint8_t>* out, T value) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
  out->insert(out->end(), p, p + sizeof(T));
}

// Expects `fn` to throw InputError whose message contains every one of `parts`.
template <typename Fn>
void ExpectInputError(Fn fn, std::initializer_list<std::string> parts) {
  try {
    fn();
    ADD_FAILURE() << "no InputError thrown";
  } catch (const InputError& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos)
          << "'" << part << "' not in: " << e.what();
  }
}

// ---------------------------------------------------------------------------
// PLY

TEST(PlyTest, RealSweepHasDocumentedCountsAndRanges) {
  BEV_REQUIRE_FIXTURE(log_dir, FixtureLog());
  const LidarSweep sweep = ReadPly(log_dir / "lidar" / ("PC_" + std::to_string(kSweepNs) + ".ply"));
  ASSERT_EQ(sweep.points.size(), 91083u);
  ASSERT_EQ(sweep.intensity.size(), 91083u);
  ASSERT_EQ(sweep.laser_number.size(), 91083u);
  int min_laser = 1000, max_laser = -1, min_intensity = 1000, max_intensity = -1;
  double min_range = 1e9, max_range = 0;
  for (std::size_t i = 0; i < sweep.points.size(); ++i) {
    min_laser = std::min<int>(min_laser, sweep.laser_number[i]);
    max_laser = std::max<int>(max_laser, sweep.laser_number[i]);
    min_intensity = std::min<int>(min_intensity, sweep.intensity[i]);
    max_intensity = std::max<int>(max_intensity, sweep.intensity[i]);
    const double range = sweep.points[i].cast<double>().norm();
    min_range = std::min(min_range, range);
    max_range = std::max(max_range, range);
  }
  EXPECT_EQ(min_laser, 0);
  EXPECT_EQ(max_laser, 31);
  EXPECT_EQ(min_intensity, 0);
  EXPECT_EQ(max_intensity, 255);
  // README: no return within 2 m (the car body); range 2.3 .. 219 m.
  EXPECT_GT(min_range, 2.0);
  EXPECT_NEAR(max_range, 219, 1.0);
}

TEST(PlyTest, RealSweepFirstRecordMatchesRawBytes) {
  BEV_REQUIRE_FIXTURE(log_dir, FixtureLog());
  const fs::path path = log_dir / "lidar" / ("PC_" + std::to_string(kSweepNs) + ".ply");
  const std::vector<std::uint8_t> bytes = ReadFileBytes(path);
  const std::string text(bytes.begin(), bytes.begin() + 400);
  const std::size_t body = text.find("end_header\n") + 11;
  // Record 1 (the second), decoded by hand: 15 bytes = 3 float + uchar + ushort.
  float x, y, z;
  std::uint16_t laser;
  std::memcpy(&x, &bytes[body + 15], 4);
  std::memcpy(&y, &bytes[body + 19], 4);
  std::memcpy(&z, &bytes[body + 23], 4);
  std::memcpy(&laser, &bytes[body + 28], 2);
  const LidarSweep sweep = ParsePly(bytes, path);
  EXPECT_EQ(sweep.points[1].x(), x);
  EXPECT_EQ(sweep.points[1].y(), y);
  EXPECT_EQ(sweep.points[1].z(), z);
  EXPECT_EQ(sweep.intensity[1], bytes[body + 27]);
  EXPECT_EQ(sweep.laser_number[1], laser);
}

std::vector<std::uint8_t> ShuffledPly() {
  // Properties in a different order and types than Argoverse writes, with a
  // leading element that must be skipped.
  std::vector<std::uint8_t> bytes = Bytes(
      "ply\nformat binary_little_endian 1.0\ncomment made by hand\n"
      "element camera 1\nproperty short id\n"
      "element vertex 2\nproperty ushort laser_number\nproperty double z\n"
      "property float x\nproperty uint intensity\nproperty float y\nend_header\n");
  Append<std::int16_t>(&bytes, 7);
  Append<std::uint16_t>(&bytes, 31);
  Append<double>(&bytes, -1.5);
  Append<float>(&bytes, 10.25f);
  Append<std::uint32_t>(&bytes, 200);
  Append<float>(&bytes, -3.0f);
  Append<std::uint16_t>(&bytes, 0);
  Append<double>(&bytes, 2.0);
  Append<float>(&bytes, 0.5f);
  Append<std::uint32_t>(&bytes, 0);
  Append<float>(&bytes, 4.0f);
  return bytes;
}

TEST(PlyTest, HeaderDrivesPropertyOrderAndTypes) {
  const LidarSweep sweep = ParsePly(ShuffledPly(), "shuffled.ply");
  ASSERT_EQ(sweep.points.size(), 2u);
  EXPECT_EQ(sweep.points[0], Eigen::Vector3f(10.25f, -3.0f, -1.5f));
  EXPECT_EQ(sweep.points[1], Eigen::Vector3f(0.5f, 4.0f, 2.0f));
  EXPECT_EQ(sweep.laser_number, (std::vector<std::uint16_t>{31, 0}));
  EXPECT_EQ(sweep.intensity, (std::vector<std::uint8_t>{200, 0}));
}

// x, y, z as consecutive float32s after another property (read as one run
// per vertex); kPointsOnly leaves the other columns unread, so an intensity
// that does not fit its type fails only kAll.
TEST(PlyTest, ConsecutiveFloatCoordinatesAndPointsOnly) {
  std::vector<std::uint8_t> bytes = Bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty uint intensity\n"
      "property float x\nproperty float y\nproperty float z\nproperty ushort laser_number\nend_header\n");
  Append<std::uint32_t>(&bytes, 300);
  Append<float>(&bytes, 1.5f);
  Append<float>(&bytes, -2.25f);
  Append<float>(&bytes, 0.125f);
  Append<std::uint16_t>(&bytes, 9);
  Append<std::uint32_t>(&bytes, 4);
  Append<float>(&bytes, -7.0f);
  Append<float>(&bytes, 8.5f);
  Append<float>(&bytes, 1e-3f);
  Append<std::uint16_t>(&bytes, 31);
  const LidarSweep points = ParsePly(bytes, "packed.ply", PlyColumns::kPointsOnly);
  ASSERT_EQ(points.points.size(), 2u);
  EXPECT_EQ(points.points[0], Eigen::Vector3f(1.5f, -2.25f, 0.125f));
  EXPECT_EQ(points.points[1], Eigen::Vector3f(-7.0f, 8.5f, 1e-3f));
  EXPECT_TRUE(points.intensity.empty());
  EXPECT_TRUE(points.laser_number.empty());
  ExpectInputError([&] { ParsePly(bytes, "packed.ply"); }, {"packed.ply", "intensity"});
  // The shuffled file's points are the same either way.
  EXPECT_EQ(ParsePly(ShuffledPly(), "s.ply", PlyColumns::kPointsOnly).points,
            ParsePly(ShuffledPly(), "s.ply").points);
}

TEST(PlyTest, TruncatedBodyIsInputError) {
  std::vector<std::uint8_t> bytes = ShuffledPly();
  bytes.pop_back();
  ExpectInputError([&] { ParsePly(bytes, "short.ply"); }, {"short.ply", "vertex", "truncated"});
}

TEST(PlyTest, WrongHeadersAreInputErrors) {
  ExpectInputError([] { ParsePly(Bytes("plx\nend_header\n"), "a.ply"); }, {"a.ply", "magic"});
  ExpectInputError(
      [] {
        ParsePly(Bytes("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n"),
                 "b.ply");
      },
      {"b.ply", "format", "ascii"});
  ExpectInputError(
      [] {
        ParsePly(Bytes("ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
                       "property float x\nproperty float y\n"),
                 "c.ply");
      },
      {"c.ply", "end_header"});
  ExpectInputError(
      [] {
        ParsePly(Bytes("ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
                       "property half x\nend_header\n"),
                 "d.ply");
      },
      {"d.ply", "'x'", "unknown property type"});
  std::vector<std::uint8_t> no_z = Bytes(
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\n"
      "property float x\nproperty float y\nend_header\n");
  Append<float>(&no_z, 1);
  Append<float>(&no_z, 2);
  ExpectInputError([&] { ParsePly(no_z, "e.ply"); }, {"e.ply", "'z'", "missing"});
  ExpectInputError(
      [] {
        ParsePly(Bytes("ply\nformat binary_big_endian 1.0\nelement vertex 0\n"
                       "property float x\nend_header\n"),
                 "f.ply");
      },
      {"f.ply", "binary_little_endian"});
}

// ---------------------------------------------------------------------------
// NPY

// An .npy file assembled by hand, as numpy's format.write_array lays it out.
std::vector<std::uint8_t> MakeNpy(int major, const std::string& dict,
                                  const std::vector<std::uint8_t>& data) {
  std::vector<std::uint8_t> bytes = Bytes("\x93NUMPY");
  bytes.push_back(static_cast<std::uint8_t>(major));
  bytes.push_back(0);
  const std::size_t prefix = major == 1 ? 10 : 12;
  std::string header = dict;
  while ((prefix + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  if (major == 1) {
    Append<std::uint16_t>(&bytes, static_cast<std::uint16_t>(header.size()));
  } else {
    Append<std::uint32_t>(&bytes, static_cast<std::uint32_t>(header.size()));
  }
  bytes.insert(bytes.end(), header.begin(), header.end());
  bytes.insert(bytes.end(), data.begin(), data.end());
  return bytes;
}

TEST(NpyTest, ReadsEveryVersionAndDtype) {
  std::vector<std::uint8_t> f8;
  for (double v : {1.0, 0.0, -100.5, 0.0, -1.0, 2500.25, 0.0, 0.0, 1.0}) Append(&f8, v);
  for (int major : {1, 2, 3}) {
    SCOPED_TRACE(major);
    const NpyArray array = NpyArray::Parse(
        MakeNpy(major, "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }", f8), "m.npy");
    EXPECT_EQ(array.format_major_version(), major);
    EXPECT_EQ(array.dtype().kind, 'f');
    EXPECT_EQ(array.dtype().item_size, 8);
    EXPECT_EQ(array.shape(), (std::vector<std::int64_t>{3, 3}));
    EXPECT_EQ(array.ValueAsDouble(2), -100.5);
    const Eigen::Matrix3d m = Se2MatrixFromNpy(array);
    EXPECT_EQ(m(0, 2), -100.5);
    EXPECT_EQ(m(1, 1), -1.0);
    EXPECT_EQ(m(1, 2), 2500.25);
  }
  std::vector<std::uint8_t> f4;
  for (float v : {1.5f, -2.0f, 3.25f}) Append(&f4, v);
  const NpyArray floats = NpyArray::Parse(
      MakeNpy(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }", f4), "f.npy");
  EXPECT_EQ(floats.ValueAsDouble(1), -2.0);
  const NpyArray bytes = NpyArray::Parse(
      MakeNpy(1, "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3), }", {0, 1, 2, 3, 4, 5}),
      "u.npy");
  EXPECT_EQ(bytes.num_elements(), 6u);
  EXPECT_EQ(bytes.data()[4], 4);
}

TEST(NpyTest, FortranOrderRasterIsTransposedToRowMajor) {
  // shape (2, 3) stored column by column: [[0, 1, 2], [3, 4, 5]] -> 0 3 1 4 2 5.
  const NpyArray array = NpyArray::Parse(
      MakeNpy(1, "{'descr': '|u1', 'fortran_order': True, 'shape': (2, 3), }", {0, 3, 1, 4, 2, 5}),
      "f.npy");
  const scene::RasterMap map = MakeDrivableRaster(array, Eigen::Matrix3d::Identity());
  EXPECT_EQ(map.rows, 2);
  EXPECT_EQ(map.cols, 3);
  EXPECT_EQ(map.values, (std::vector<std::uint8_t>{0, 1, 2, 3, 4, 5}));
}

TEST(NpyTest, MemoryMappedFileMatchesBytes) {
  const fs::path dir = testing::MakeTempDir("npy");
  std::vector<std::uint8_t> data(1000 * 700);
  for (std::size_t i = 0; i < data.size(); ++i) data[i] = static_cast<std::uint8_t>(i * 7 % 251);
  const std::vector<std::uint8_t> file =
      MakeNpy(1, "{'descr': '|u1', 'fortran_order': False, 'shape': (1000, 700), }", data);
  WriteFileAtomic(dir / "big.npy", file);
  const NpyArray array = NpyArray::Read(dir / "big.npy");
  ASSERT_EQ(array.data().size(), data.size());
  EXPECT_TRUE(std::equal(data.begin(), data.end(), array.data().begin()));
  fs::remove_all(dir);
}

TEST(NpyTest, BadInputsAreInputErrors) {
  ExpectInputError([] { NpyArray::Parse(Bytes("\x93NUMPX\x01\x00\x00\x00"), "bad.npy"); },
                   {"bad.npy", "magic"});
  ExpectInputError(
      [] {
        NpyArray::Parse(MakeNpy(4, "{'descr': '|u1', 'fortran_order': False, 'shape': (1,), }", {1}),
                        "v.npy");
      },
      {"v.npy", "version"});
  ExpectInputError(
      [] {
        NpyArray::Parse(
            MakeNpy(1, "{'descr': '>f8', 'fortran_order': False, 'shape': (1,), }", {0, 0, 0, 0, 0, 0, 0, 0}),
            "be.npy");
      },
      {"be.npy", "descr", ">f8"});
  ExpectInputError(
      [] {
        NpyArray::Parse(MakeNpy(1, "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 2), }", {1, 2, 3}),
                        "t.npy");
      },
      {"t.npy", "shape", "truncated"});
  ExpectInputError(
      [] { NpyArray::Parse(MakeNpy(1, "{'descr': '|u1', 'shape': (1,), }", {1}), "o.npy"); },
      {"o.npy", "fortran_order", "missing"});
  std::vector<std::uint8_t> f8;
  for (double v : {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5, 0.0, 1.0}) Append(&f8, v);
  ExpectInputError(
      [&] {
        Se2MatrixFromNpy(NpyArray::Parse(
            MakeNpy(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }", f8), "s.npy"));
      },
      {"s.npy", "row 2"});
}

// ---------------------------------------------------------------------------
// Calibration, poses, labels

TEST(CalibrationTest, RingFrontCenterLooksAlongVehicleX) {
  BEV_REQUIRE_FIXTURE(log_dir, FixtureLog());
  const VehicleCalibration calibration =
      ReadVehicleCalibration(log_dir / "vehicle_calibration_info.json");
  EXPECT_EQ(calibration.cameras.size(), 9u);
  for (std::string_view name : kRingCameras) EXPECT_NE(calibration.Find(name), nullptr) << name;
  EXPECT_NE(calibration.Find("stereo_front_left"), nullptr);
  const CameraCalibration* front = calibration.Find("ring_front_center");
  ASSERT_NE(front, nullptr);
  // Camera z (optical axis) in the vehicle frame is +x; camera x (right) is -y.
  const Eigen::Matrix3d r = front->ego_from_camera.linear();
  EXPECT_GT(r.col(2).dot(Eigen::Vector3d::UnitX()), 0.999);
  EXPECT_GT(r.col(0).dot(-Eigen::Vector3d::UnitY()), 0.999);
  EXPECT_GT(r.col(1).dot(-Eigen::Vector3d::UnitZ()), 0.999);
  EXPECT_NEAR(front->ego_from_camera.translation().x(), 1.65, 0.01);
  EXPECT_NEAR(front->ego_from_camera.translation().y(), 0.00, 0.01);
  EXPECT_NEAR(front->ego_from_camera.translation().z(), 1.36, 0.01);
  EXPECT_DOUBLE_EQ(front->focal_length_x_px, 1392.1069298937407);
  EXPECT_EQ(front->distortion_coefficients.size(), 3u);
  // Up lidar: nearly identity rotation, 1.57 m up.
  EXPECT_NEAR(calibration.ego_from_up_lidar.translation().z(), 1.5700506059693788, 1e-12);
}

// Independent pinhole projection: z > 0, 0 <= u < 1920, 0 <= v < 1200.
TEST(CalibrationTest, ReaderAndProjectionReproduceFixtureInViewCount) {
  BEV_REQUIRE_FIXTURE(log_dir, FixtureLog());
  const VehicleCalibration calibration =
      ReadVehicleCalibration(log_dir / "vehicle_calibration_info.json");
  const CameraCalibration& cam = *calibration.Find("ring_front_center");
  const LidarSweep sweep = ReadPly(log_dir / "lidar" / ("PC_" + std::to_string(kSweepNs) + ".ply"));
  const geom::Rigid3 camera_from_ego = cam.ego_from_camera.inverse();
  int in_view = 0;
  for (const Eigen::Vector3f& p : sweep.points) {
    const Eigen::Vector3d c = camera_from_ego * p.cast<double>();
    if (c.z() <= 0) continue;
    const double u = cam.focal_length_x_px * c.x() / c.z() + cam.focal_center_x_px;
    const double v = cam.focal_length_y_px * c.y() / c.z() + cam.focal_center_y_px;
    if (u >= 0 && u < kRingImageWidthPx && v >= 0 && v < kRingImageHeightPx) ++in_view;
  }
  EXPECT_EQ(in_view, 14693);  // fixture README
}

TEST(CalibrationTest, MissingFieldNamesFileCameraAndField) {
  const std::string text = R"({"camera_data_": [{"key": "image_raw_ring_front_center", "value": {
      "focal_length_x_px_": 1000, "focal_length_y_px_": 1000, "focal_center_x_px_": 960,
      "skew_": 0, "vehicle_SE3_camera_": {"rotation": {"coefficients": [1, 0, 0, 0]},
      "translation": [0, 0, 0]}}}]})";
  ExpectInputError([&] { ParseVehicleCalibration(text, "calib.json"); },
                   {"calib.json", "image_raw_ring_front_center", "focal_center_y_px_", "missing"});
  const std::string no_lidar = R"({"camera_data_": []})";
  ExpectInputError([&] { ParseVehicleCalibration(no_lidar, "c2.json"); },
                   {"c2.json", "vehicle_SE3_up_lidar_", "missing"});
  const std::string bad_rotation = R"({"camera_data_": [], "vehicle_SE3_up_lidar_":
      {"rotation": {"coefficients": [1, 0, 0]}, "translation": [0, 0, 0]}})";
  ExpectInputError([&] { ParseVehicleCalibration(bad_rotation, "c3.json"); },
                   {"c3.json", "vehicle_SE3_up_lidar_", "coefficients", "4 numbers"});
}

TEST(LogFilesTest, PoseQuaternionIsWxyz) {
  // 90 degrees about z: [w, x, y, z] = [cos 45, 0, 0, sin 45].
  const double h = std::sqrt(0.5);
  const geom::Rigid3 pose = ParseCityFromEgo(
      R"({"rotation": [)" + std::to_string(h) + ", 0, 0, " + std::to_string(h) +
          R"(], "translation": [100, 200, 3]})",
      "p.json");
  const Eigen::Vector3d x_in_city = pose * Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(x_in_city.x(), 100, 1e-6);
  EXPECT_NEAR(x_in_city.y(), 201, 1e-6);
  EXPECT_NEAR(x_in_city.z(), 3, 1e-6);
  ExpectInputError([] { ParseCityFromEgo(R"({"rotation": [1, 0, 0, 0]})", "p2.json"); },
                   {"p2.json", "translation"});
}

TEST(LogFilesTest, LabelRotationIsXyzw) {
  // 90 degrees about z stored {x, y, z, w}.
  const std::string text = R"([{"center": {"x": 5, "y": -2, "z": 0.8},
      "rotation": {"x": 0, "y": 0, "z": 0.7071067811865476, "w": 0.7071067811865476},
      "length": 4.5, "width": 1.9, "height": 1.6, "label_class": "VEHICLE",
      "track_label_uuid": "abc", "timestamp": 315971347819783000, "occlusion": 0}])";
  const std::vector<TrackedObject> objects = ParseTrackedObjects(text, "l.json");
  ASSERT_EQ(objects.size(), 1u);
  const Eigen::Vector3d length_axis = objects[0].ego_from_object * Eigen::Vector3d::UnitX();
  EXPECT_NEAR(length_axis.y(), 1.0, 1e-12);
  EXPECT_EQ(objects[0].center_ego, Eigen::Vector3d(5, -2, 0.8));
  EXPECT_EQ(objects[0].length_m, 4.5);
  EXPECT_EQ(objects[0].track_label_uuid, "abc");
  EXPECT_EQ(objects[0].timestamp_ns, 315971347819783000);
  ExpectInputError(
      [] { ParseTrackedObjects(R"([{"center": {"x": 1, "y": 2, "z": 3}}])", "l2.json"); },
      {"l2.json", "record 0", "rotation"});
}

TEST(LogFilesTest, LabelFieldsFollowTheJsonRulesOfTheOtherReaders) {
  // The last of duplicate keys wins; integers are numbers; optional fields
  // may be absent or (occlusion) null.
  const std::vector<TrackedObject> objects = ParseTrackedObjects(
      R"([{"center": {"x": 5, "y": -2, "z": 1, "x": 6},
           "rotation": {"x": 0, "y": 0, "z": 0, "w": 1},
           "length": 1.0, "width": 2, "height": 1.5, "length": 4.5, "label_class": "BUS",
           "occlusion": null},
          {"center": {"x": 0.5, "y": 0.25, "z": 0.125}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1.004},
           "length": 3, "width": 2, "height": 1, "label_class": "VEHICLE", "label_class": "PEDESTRIAN",
           "occlusion": 100, "timestamp": 7, "track_label_uuid": "u"}])",
      "l.json");
  ASSERT_EQ(objects.size(), 2u);
  EXPECT_EQ(objects[0].center_ego, Eigen::Vector3d(6, -2, 1));
  EXPECT_EQ(objects[0].length_m, 4.5);
  EXPECT_EQ(objects[0].width_m, 2.0);
  EXPECT_EQ(objects[0].label_class, "BUS");
  EXPECT_EQ(objects[0].occlusion, -1);
  EXPECT_EQ(objects[0].timestamp_ns, 0);
  EXPECT_EQ(objects[0].track_label_uuid, "");
  EXPECT_EQ(objects[1].center_ego, Eigen::Vector3d(0.5, 0.25, 0.125));
  EXPECT_EQ(objects[1].ego_from_object.w(), 1.0);  // normalised
  EXPECT_EQ(objects[1].label_class, "PEDESTRIAN");
  EXPECT_EQ(objects[1].occlusion, 100);
  EXPECT_EQ(objects[1].timestamp_ns, 7);
  EXPECT_EQ(objects[1].track_label_uuid, "u");
  // Each wrong field is named with its file and record.
  const std::string good = R"("rotation": {"x": 0, "y": 0, "z": 0, "w": 1}, "length": 3,
      "width": 2, "height": 1, "label_class": "VEHICLE")";
  ExpectInputError([] { ParseTrackedObjects(R"({"center": 1})", "a.json"); },
                   {"a.json", "expected a JSON list of objects"});
  ExpectInputError([] { ParseTrackedObjects("[1]", "b.json"); },
                   {"b.json", "record 0", "center", "not an object"});
  ExpectInputError([&] { ParseTrackedObjects(R"([{"center": {"x": "1", "y": 0, "z": 0}, )" + good + "}]", "c.json"); },
                   {"c.json", "record 0", "x", "expected a number"});
  ExpectInputError([&] { ParseTrackedObjects(R"([{"center": {"x": 1, "y": 0, "z": 0}, )" + good +
                                                 R"(, "occlusion": 2.5}])", "d.json"); },
                   {"d.json", "record 0", "occlusion", "expected an integer"});
  ExpectInputError([&] { ParseTrackedObjects(R"([{"center": {"x": 1, "y": 0, "z": 0}, )" + good +
                                                 R"(, "track_label_uuid": 5}])", "e.json"); },
                   {"e.json", "record 0", "track_label_uuid", "expected a string"});
  ExpectInputError([&] { ParseTrackedObjects(R"([{"center": {"x": 1, "y": 0, "z": 0}, )" + good +
                                                 R"(, "timestamp": "now"}])", "f.json"); },
                   {"f.json", "record 0", "timestamp", "expected an integer"});
  ExpectInputError([] { ParseTrackedObjects("[{", "g.json"); }, {"g.json", "invalid JSON"});
}

// Fuzz findings (fuzz/README.md): a number beyond double range made nlohmann
// throw out_of_range, which escaped as a raw library error (exit 1) instead of
// an InputError naming the file. The first two inputs are the fuzzers' own.
TEST(LogFilesTest, NumberOverflowIsAnInputErrorNamingTheFile) {
  ExpectInputError([] { ParseTrackedObjects("81e400er]", "labels.json"); },
                   {"labels.json", "invalid JSON", "overflow"});
  ExpectInputError(
      [] {
        ParseCityFromEgo(R"({"rotation": [1.0, 0.0, 0.0, 0.0], )"
                         R"("translation": [-111e400975952, 846.5, 0.33]})",
                         "pose.json");
      },
      {"pose.json", "invalid JSON"});
  ExpectInputError(
      [] { ParseVehicleCalibration(R"({"camera_data_": [], "skew_": 1.1e400})", "calibration.json"); },
      {"calibration.json", "invalid JSON"});
}

TEST(LogFilesTest, ClassMappingFollowsLabelSemantics) {
  const ClassList& c = kArgoverseClasses;
  EXPECT_EQ(ArgoverseClassIndex("VEHICLE"), c.IndexOf("vehicle"));
  EXPECT_EQ(ArgoverseClassIndex("EMERGENCY_VEHICLE"), c.IndexOf("vehicle"));
  EXPECT_EQ(ArgoverseClassIndex("PEDESTRIAN"), c.IndexOf("pedestrian"));
  EXPECT_EQ(ArgoverseClassIndex("LARGE_VEHICLE"), c.IndexOf("large_vehicle"));
  EXPECT_EQ(ArgoverseClassIndex("BICYCLE"), c.IndexOf("bicycle"));
  EXPECT_EQ(ArgoverseClassIndex("BICYCLIST"), c.IndexOf("bicycle"));
  EXPECT_EQ(ArgoverseClassIndex("BUS"), c.IndexOf("bus"));
  EXPECT_EQ(ArgoverseClassIndex("TRAILER"), c.IndexOf("trailer"));
  EXPECT_EQ(ArgoverseClassIndex("MOTORCYCLE"), c.IndexOf("motorcycle"));
  EXPECT_EQ(ArgoverseClassIndex("MOTORCYCLIST"), c.IndexOf("motorcycle"));
  EXPECT_EQ(ArgoverseClassIndex("MOPED"), c.IndexOf("motorcycle"));
  EXPECT_EQ(c.IndexOf("motorcycle"), 7);
  for (const char* unmapped : {"ON_ROAD_OBSTACLE", "OTHER_MOVER", "STROLLER", "ANIMAL", "vehicle"})
    EXPECT_EQ(ArgoverseClassIndex(unmapped), -1) << unmapped;
}

// ---------------------------------------------------------------------------
// Synchronisation and samples

TEST(SyncTest, NearestWithinHalfIntervalInclusive) {
  const std::vector<std::int64_t> images = {1'000'000'000, 1'033'333'333, 1'066'666'667};
  const std::int64_t half = kHalfRingCameraPeriodNs;
  EXPECT_EQ(half, 16'666'666);
  EXPECT_EQ(NearestTimestamp(images, 1'000'000'000 + half, half), 1'000'000'000);  // 16.666666 ms
  // 1'016'666'667 is 16'666'667 ns after the first and 16'666'666 before the second.
  EXPECT_EQ(NearestTimestamp(images, 1'016'666'667, half), 1'033'333'333);
  EXPECT_EQ(NearestTimestamp(images, 1'000'000'000 - half, half), 1'000'000'000);
  EXPECT_EQ(NearestTimestamp(images, 1'000'000'000 - half - 1, half), std::nullopt);
  EXPECT_EQ(NearestTimestamp(images, 1'066'666'667 + half + 1, half), std::nullopt);
  EXPECT_EQ(NearestTimestamp(images, 1'066'666'667 + half, half), 1'066'666'667);
  // A tie goes to the earlier image.
  EXPECT_EQ(NearestTimestamp(std::vector<std::int64_t>{100, 200}, 150, 50), 100);
  EXPECT_EQ(NearestTimestamp(std::vector<std::int64_t>{}, 150, 50), std::nullopt);
  // The limit is a parameter.
  const std::vector<std::int64_t> one = {1'000'000'000};
  EXPECT_EQ(NearestTimestamp(one, 1'000'000'000 + 18'000'000, half), std::nullopt);
  EXPECT_EQ(NearestTimestamp(one, 1'000'000'000 + 18'000'000, 18'666'667), 1'000'000'000);
}

// A log made from the fixture's real files, with images placed at chosen offsets.
fs::path MakeLogFromFixture(const fs::path& fixture_log, const fs::path& root) {
  const fs::path dir = root / "train1" / kLog;
  fs::create_directories(dir / "lidar");
  fs::create_directories(dir / "poses");
  fs::create_directories(dir / "per_sweep_annotations_amodal");
  fs::copy_file(fixture_log / "vehicle_calibration_info.json", dir / "vehicle_calibration_info.json");
  fs::copy_file(fixture_log / "city_info.json", dir / "city_info.json");
  const std::string ts = std::to_string(kSweepNs);
  fs::copy_file(fixture_log / "lidar" / ("PC_" + ts + ".ply"), dir / "lidar" / ("PC_" + ts + ".ply"));
  const double h = std::sqrt(0.5);  // 90 degrees about z, then 1000, 2000 m away
  WriteFileAtomic(dir / "poses" / ("city_SE3_egovehicle_" + ts + ".json"),
                  R"({"rotation": [)" + std::to_string(h) + ", 0, 0, " + std::to_string(h) +
                      R"(], "translation": [1000, 2000, 10]})");
  WriteFileAtomic(dir / "per_sweep_annotations_amodal" / ("tracked_object_labels_" + ts + ".json"),
                  R"([{"center": {"x": 10, "y": 0, "z": 0.8}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1},
                      "length": 4, "width": 2, "height": 1.6, "label_class": "BICYCLIST"},
                      {"center": {"x": 0, "y": 5, "z": 0.5}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1},
                      "length": 1, "width": 1, "height": 1, "label_class": "ANIMAL"}])");
  auto image = [&](const std::string& camera, std::int64_t offset_ns) {
    fs::create_directories(dir / camera);
    WriteFileAtomic(dir / camera / (camera + "_" + std::to_string(kSweepNs + offset_ns) + ".jpg"),
                    std::string("not read by BuildSample"));
  };
  image("ring_front_center", kHalfRingCameraPeriodNs);        // just inside
  image("ring_front_left", kHalfRingCameraPeriodNs + 1);      // just outside
  image("ring_front_right", -kHalfRingCameraPeriodNs);        // just inside, before
  image("ring_rear_left", -kHalfRingCameraPeriodNs - 1);      // just outside, before
  image("ring_rear_right", 0);
  image("ring_side_left", 40'000'000);
  // ring_side_right has no folder at all.
  return dir;
}

TEST(BuildSampleTest, CamerasOutsideTheLimitAreSkippedAndCounted) {
  BEV_REQUIRE_FIXTURE(fixture_log, FixtureLog());
  const fs::path root = testing::MakeTempDir("argo-log");
  MakeLogFromFixture(fixture_log, root);
  EXPECT_EQ(ListLogIds(root, "train1"), std::vector<std::string>{kLog});
  const Log log = OpenLog(root, "train1", kLog);
  EXPECT_EQ(log.city, "PIT");
  EXPECT_EQ(log.lidar_timestamps_ns, std::vector<std::int64_t>{kSweepNs});
  SampleStats stats;
  const scene::Sample sample = BuildSample(log, kSweepNs, SampleOptions{}, nullptr, &stats);
  EXPECT_EQ(stats.cameras_used, 3);
  EXPECT_EQ(stats.cameras_skipped, 4);
  ASSERT_EQ(sample.cameras.size(), 3u);
  EXPECT_EQ(sample.cameras[0].channel, "ring_front_center");
  EXPECT_EQ(sample.cameras[1].channel, "ring_front_right");
  EXPECT_EQ(sample.cameras[2].channel, "ring_rear_right");
  const std::string image_ts = std::to_string(kSweepNs + kHalfRingCameraPeriodNs);
  EXPECT_EQ(sample.cameras[0].key, std::string(kLog) + "_ring_front_center_" + image_ts);
  EXPECT_EQ(sample.cameras[0].image_path, std::string("train1/") + kLog +
                                              "/ring_front_center/ring_front_center_" + image_ts +
                                              ".jpg");
  EXPECT_EQ(sample.cameras[0].width_px, 1920);
  EXPECT_EQ(sample.cameras[0].height_px, 1200);
  EXPECT_DOUBLE_EQ(sample.cameras[0].intrinsics(0, 0), 1392.1069298937407);
  EXPECT_EQ(sample.token, std::string(kLog) + "_" + std::to_string(kSweepNs));
  EXPECT_EQ(sample.location, "PIT");

  // The front camera looks along ego +x, which the pose turns to city +y;
  // it sits 1.65 m ahead of the ego origin, i.e. at city (1000, 2001.65).
  const geom::Rigid3& world_from_camera = sample.cameras[0].world_from_camera;
  EXPECT_GT(world_from_camera.linear().col(2).dot(Eigen::Vector3d::UnitY()), 0.999);
  EXPECT_NEAR(world_from_camera.translation().x(), 1000.0, 0.01);
  EXPECT_NEAR(world_from_camera.translation().y(), 2001.65, 0.01);

  ASSERT_EQ(sample.boxes.size(), 2u);
  EXPECT_NEAR(sample.boxes[0].center_world.x(), 1000.0, 1e-6);  // 10 m ahead -> +y
  EXPECT_NEAR(sample.boxes[0].center_world.y(), 2010.0, 1e-6);
  EXPECT_NEAR(sample.boxes[0].center_world.z(), 10.8, 1e-6);
  EXPECT_NEAR((sample.boxes[0].world_from_box_rotation * Eigen::Vector3d::UnitX()).y(), 1.0, 1e-9);
  EXPECT_EQ(sample.boxes[0].class_index, kArgoverseClasses.IndexOf("bicycle"));
  EXPECT_EQ(sample.boxes[1].category, "ANIMAL");
  EXPECT_EQ(sample.boxes[1].class_index, -1);
  EXPECT_NEAR(sample.boxes[1].center_world.x(), 995.0, 1e-6);  // 5 m left -> -x

  EXPECT_EQ(sample.sweep.points.size(), 91083u);
  EXPECT_NEAR(sample.sweep.origin_in_points.z(), 1.5700506059693788, 1e-12);
  EXPECT_NEAR(sample.sweep.world_from_points.translation().y(), 2000.0, 1e-9);
  EXPECT_EQ(sample.raster_map, nullptr);

  SampleOptions wide;
  wide.max_camera_offset_ns = 50'000'000;
  SampleStats wide_stats;
  EXPECT_EQ(BuildSample(log, kSweepNs, wide, nullptr, &wide_stats).cameras.size(), 6u);
  EXPECT_EQ(wide_stats.cameras_skipped, 1);
  fs::remove_all(root);
}

TEST(BuildSampleTest, CityMapsLoadOncePerCity) {
  const fs::path dir = testing::MakeTempDir("argo-maps");
  // 2 x 3 raster and a pixel_from_city that shifts by (-100, -200).
  WriteFileAtomic(dir / "PIT_10314_driveable_area_mat_2019_05_28.npy",
                  MakeNpy(1, "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3), }",
                          {0, 1, 1, 0, 0, 1}));
  std::vector<std::uint8_t> se2;
  for (double v : {1.0, 0.0, -100.0, 0.0, 1.0, -200.0, 0.0, 0.0, 1.0}) Append(&se2, v);
  WriteFileAtomic(dir / "PIT_10314_npyimage_to_city_se2_2019_05_28.npy",
                  MakeNpy(1, "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }", se2));
  CityMaps maps(dir);
  const auto first = maps.DrivableArea("PIT");
  const auto second = maps.DrivableArea("PIT");
  EXPECT_EQ(first.get(), second.get());
  EXPECT_EQ(first->rows, 2);
  EXPECT_EQ(first->cols, 3);
  EXPECT_EQ(first->values, (std::vector<std::uint8_t>{0, 1, 1, 0, 0, 1}));
  EXPECT_EQ(first->pixel_from_world(1, 2), -200.0);
  EXPECT_EQ(first->layer, "drivable_area");
  ExpectInputError([&] { maps.DrivableArea("MIA"); }, {"MIA", "driveable_area_mat"});
  fs::remove_all(dir);
}

}  // namespace
}  // namespace bev::dataset::argoverse
