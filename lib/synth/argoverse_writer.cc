#include "synth/argoverse_writer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string_view>

#include "core/files.h"
#include "core/npy.h"
#include "geom/pose.h"
#include "imageio/jpeg.h"
#include "synth/json_out.h"
#include "synth/lidar_sim.h"
#include "synth/random.h"
#include "synth/world.h"

namespace bev::synth {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr std::int64_t kSweepPeriodNs = 100'000'000;     // 10 Hz
constexpr std::int64_t kCameraPeriodNs = 33'333'333;     // 30 Hz
constexpr double kEgoOriginHeightM = 0.33;               // rear axle above the ground
constexpr std::int64_t kFirstLogStartNs = 315'966'000'000'000'000;
constexpr int kRingWidthPx = 1920, kRingHeightPx = 1200;
constexpr int kStereoWidthPx = 2464, kStereoHeightPx = 2056;
constexpr std::string_view kMapDate = "2019_05_28";

struct CityInfo {
  std::string_view name;
  int id;
};
constexpr std::array<CityInfo, 2> kCities = {{{"MIA", 10316}, {"PIT", 10314}}};

// Nominal mounting of the Argoverse 1.1 rig (vehicle frame: x forward, y left,
// z up): yaw of the optical axis, position, intrinsics.
struct RigCamera {
  std::string_view name;
  double yaw_deg;
  double x_m, y_m, z_m;
  double focal_px, cx_px, cy_px;
  bool stereo;
};
// File order of the real calibration (not the label order), so readers
// cannot rely on a fixed order.
constexpr std::array<RigCamera, 9> kRig = {{
    {"stereo_front_right", 0.0, 1.64, -0.15, 1.36, 3634.0, 1260.6, 1059.5, true},
    {"ring_rear_left", 150.0, 1.10, 0.25, 1.37, 1393.3, 967.3, 613.2, false},
    {"stereo_front_left", 0.0, 1.62, 0.15, 1.365, 3660.4, 1246.9, 1063.4, true},
    {"ring_rear_right", -150.0, 1.10, -0.25, 1.37, 1393.4, 951.7, 597.4, false},
    {"ring_side_left", 100.0, 1.29, 0.28, 1.37, 1395.1, 967.7, 613.3, false},
    {"ring_side_right", -100.0, 1.29, -0.29, 1.37, 1391.7, 982.0, 608.3, false},
    {"ring_front_right", -45.0, 1.51, -0.27, 1.36, 1392.4, 958.0, 608.5, false},
    {"ring_front_center", 0.0, 1.65, 0.0, 1.36, 1392.1, 980.2, 604.4, false},
    {"ring_front_left", 45.0, 1.51, 0.25, 1.365, 1393.8, 960.5, 607.4, false},
}};

struct CameraCal {
  std::string name;
  bool stereo = false;
  int width_px = 0, height_px = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 3> distortion = {0, 0, 0};
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();
};

struct LogCalibration {
  std::vector<CameraCal> cameras;  // kRig order
  geom::Rigid3 ego_from_up_lidar = geom::Rigid3::Identity();
  geom::Rigid3 ego_from_down_lidar = geom::Rigid3::Identity();
  geom::Rigid3 ego_from_down_lidar_upright = geom::Rigid3::Identity();  // for casting
};

// Camera axes (x right, y down, z forward) in a vehicle looking along +x.
Eigen::Matrix3d VehicleFromCameraBase() {
  Eigen::Matrix3d m;
  m.col(0) = -Vector3d::UnitY();
  m.col(1) = -Vector3d::UnitZ();
  m.col(2) = Vector3d::UnitX();
  return m;
}

// Per-log calibration: the nominal rig plus small deterministic offsets, as
// real Argoverse calibrations differ slightly from log to log.
LogCalibration MakeCalibration(std::uint64_t seed, int log_index) {
  Rng rng(SubSeed(seed, "argoverse-calibration", static_cast<std::uint64_t>(log_index)));
  LogCalibration cal;
  for (const RigCamera& rig : kRig) {
    CameraCal cam;
    cam.name = std::string(rig.name);
    cam.stereo = rig.stereo;
    cam.width_px = rig.stereo ? kStereoWidthPx : kRingWidthPx;
    cam.height_px = rig.stereo ? kStereoHeightPx : kRingHeightPx;
    cam.fx = cam.fy = rig.focal_px + rng.Uniform(-2.0, 2.0);
    cam.cx = rig.cx_px + rng.Uniform(-3.0, 3.0);
    cam.cy = rig.cy_px + rng.Uniform(-3.0, 3.0);
    cam.distortion = {-0.17 + rng.Uniform(-0.005, 0.005), 0.12, -0.027};
    const double yaw = (rig.yaw_deg + rng.Uniform(-0.6, 0.6)) * kDeg;
    const double pitch = rng.Uniform(-1.0, 0.4) * kDeg;  // positive looks down
    const double roll = rng.Uniform(-0.3, 0.3) * kDeg;
    cam.ego_from_camera.linear() = (Eigen::AngleAxisd(yaw, Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(pitch, Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(roll, Vector3d::UnitX()))
                                       .toRotationMatrix() *
                                   VehicleFromCameraBase();
    cam.ego_from_camera.translation() =
        Vector3d(rig.x_m + rng.Uniform(-0.01, 0.01), rig.y_m + rng.Uniform(-0.01, 0.01),
                 rig.z_m + rng.Uniform(-0.01, 0.01));
    cal.cameras.push_back(std::move(cam));
  }
  const double lidar_yaw = (-1.7 + rng.Uniform(-0.2, 0.2)) * kDeg;
  cal.ego_from_up_lidar.linear() =
      Eigen::AngleAxisd(lidar_yaw, Vector3d::UnitZ()).toRotationMatrix();
  cal.ego_from_up_lidar.translation() = Vector3d(1.35, -0.004, 1.57);
  // The lower lidar hangs upside down; its beams are modelled for an upright
  // sensor at the same place, so casting uses the upright pose.
  cal.ego_from_down_lidar_upright.linear() = cal.ego_from_up_lidar.linear();
  cal.ego_from_down_lidar_upright.translation() = Vector3d(1.35, -0.002, 1.48);
  cal.ego_from_down_lidar = cal.ego_from_down_lidar_upright;
  cal.ego_from_down_lidar.linear() =
      cal.ego_from_down_lidar_upright.linear() *
      Eigen::AngleAxisd(std::numbers::pi, Vector3d::UnitX()).toRotationMatrix() *
      Eigen::AngleAxisd(12.3 * kDeg, Vector3d::UnitY()).toRotationMatrix();
  return cal;
}

// "8-4-4-4-12" hex, like Argoverse log ids and track uuids.
std::string Uuid(std::uint64_t seed, std::string_view key) {
  const std::string hex = Token(seed, key);
  return hex.substr(0, 8) + "-" + hex.substr(8, 4) + "-" + hex.substr(12, 4) + "-" +
         hex.substr(16, 4) + "-" + hex.substr(20, 12);
}

struct Totals {
  std::int64_t files = 0;
  std::int64_t bytes = 0;
  void Add(std::uint64_t size) {
    ++files;
    bytes += static_cast<std::int64_t>(size);
  }
};

void WriteBytes(const fs::path& path, std::span<const std::uint8_t> bytes, Totals* totals) {
  WriteFileAtomic(path, bytes);
  totals->Add(bytes.size());
}

void WriteSe3(JsonStreamWriter& json, const geom::Rigid3& pose) {
  const std::array<double, 4> q = geom::QuaternionWxyz(pose.linear());
  json.Key("rotation");
  json.BeginObject();
  json.Key("coefficients");
  json.Floats({q[0], q[1], q[2], q[3]});
  json.EndObject();
  const Vector3d t = pose.translation();
  json.Key("translation");
  json.Floats({t.x(), t.y(), t.z()});
}

void WriteCalibration(const fs::path& path, const LogCalibration& cal, Totals* totals) {
  JsonStreamWriter json(path);
  json.compact = true;
  json.BeginObject();
  json.Key("camera_data_");
  json.BeginArray();
  for (const CameraCal& cam : cal.cameras) {
    json.BeginObject();
    json.Field("key", "image_raw_" + cam.name);
    json.Key("value");
    json.BeginObject();
    json.FieldFloat("focal_length_x_px_", cam.fx);
    json.FieldFloat("focal_length_y_px_", cam.fy);
    json.FieldFloat("focal_center_x_px_", cam.cx);
    json.FieldFloat("focal_center_y_px_", cam.cy);
    json.FieldFloat("skew_", 0.0);
    json.Key("distortion_coefficients_");
    json.Floats(cam.distortion);
    json.Key("vehicle_SE3_camera_");
    json.BeginObject();
    WriteSe3(json, cam.ego_from_camera);
    json.EndObject();
    json.EndObject();
    json.EndObject();
  }
  json.EndArray();
  json.Key("vehicle_SE3_up_lidar_");
  json.BeginObject();
  WriteSe3(json, cal.ego_from_up_lidar);
  json.EndObject();
  json.Key("vehicle_SE3_down_lidar_");
  json.BeginObject();
  WriteSe3(json, cal.ego_from_down_lidar);
  json.EndObject();
  json.EndObject();
  totals->Add(json.Finish());
}

void WritePose(const fs::path& path, const geom::Rigid3& city_from_ego, Totals* totals) {
  JsonStreamWriter json(path);
  json.compact = true;
  json.BeginObject();
  const std::array<double, 4> q = geom::QuaternionWxyz(city_from_ego.linear());
  json.Key("rotation");
  json.Floats({q[0], q[1], q[2], q[3]});
  const Vector3d t = city_from_ego.translation();
  json.Key("translation");
  json.Floats({t.x(), t.y(), t.z()});
  json.EndObject();
  totals->Add(json.Finish());
}

// ---------------------------------------------------------------------------
// Binary files

// The header of the real Argoverse sweeps, byte for byte.
std::vector<std::uint8_t> EncodePly(std::span<const Eigen::Vector3f> points,
                                    std::span<const std::uint8_t> intensity,
                                    std::span<const std::uint16_t> laser_number) {
  const std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex " +
                             std::to_string(points.size()) +
                             "\nproperty float x\nproperty float y\nproperty float z\n"
                             "property uchar intensity\nproperty ushort laser_number\nend_header\n";
  std::vector<std::uint8_t> bytes(header.size() + points.size() * 15);
  std::memcpy(bytes.data(), header.data(), header.size());
  std::uint8_t* p = bytes.data() + header.size();
  for (std::size_t i = 0; i < points.size(); ++i, p += 15) {
    std::memcpy(p, points[i].data(), 12);
    p[12] = intensity[i];
    std::memcpy(p + 13, &laser_number[i], 2);
  }
  return bytes;
}

// A C-order 2-D .npy: core's header, then the data.
std::vector<std::uint8_t> EncodeNpy(const std::string& descr, int rows, int cols,
                                    std::span<const std::uint8_t> data) {
  const std::size_t shape[2] = {static_cast<std::size_t>(rows), static_cast<std::size_t>(cols)};
  std::vector<std::uint8_t> bytes = EncodeNpyHeader(descr, shape);
  bytes.insert(bytes.end(), data.begin(), data.end());
  return bytes;
}

template <typename T>
std::span<const std::uint8_t> AsBytes(const std::vector<T>& values) {
  return {reinterpret_cast<const std::uint8_t*>(values.data()), values.size() * sizeof(T)};
}

// ---------------------------------------------------------------------------
// Maps

// Sets pixels whose centre is inside the polygon (even-odd over exterior and
// holes) by scanlines; pixel (r, c) has its centre at city (x0 + c, y0 + r).
void FillPolygonPixels(const geom::Polygon2& polygon, double x0, double y0, int rows, int cols,
                       std::vector<std::uint8_t>* raster) {
  std::vector<std::vector<double>> crossings(static_cast<std::size_t>(rows));
  auto add_ring = [&](const geom::Ring& ring) {
    for (std::size_t i = 0; i < ring.size(); ++i) {
      const geom::Point2& a = ring[i];
      const geom::Point2& b = ring[(i + 1) % ring.size()];
      const double ya = a.y() - y0, yb = b.y() - y0;
      if (ya == yb) continue;
      // Rows whose centre y lies in [min, max): half-open, so a shared vertex counts once.
      const int r_begin = std::max(0, static_cast<int>(std::ceil(std::min(ya, yb))));
      const int r_end = std::min(rows, static_cast<int>(std::ceil(std::max(ya, yb))));
      for (int r = r_begin; r < r_end; ++r)
        crossings[r].push_back(a.x() - x0 + (r - ya) * (b.x() - a.x()) / (yb - ya));
    }
  };
  add_ring(polygon.exterior);
  for (const geom::Ring& hole : polygon.holes) add_ring(hole);
  for (int r = 0; r < rows; ++r) {
    std::vector<double>& xs = crossings[r];
    std::sort(xs.begin(), xs.end());
    for (std::size_t i = 0; i + 1 < xs.size(); i += 2) {
      const int c_begin = std::max(0, static_cast<int>(std::ceil(xs[i])));
      const int c_end = std::min(cols, static_cast<int>(std::ceil(xs[i + 1])));
      for (int c = c_begin; c < c_end; ++c) (*raster)[static_cast<std::size_t>(r) * cols + c] = 1;
    }
  }
}

std::string FormatCoordinate(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3f", v);
  return buffer;
}

// One lane segment's extent for argoverse-api's hallucinated-lane index: its
// lane_id and the bounding box (xmin, ymin, xmax, ymax) of its polygon, the
// centreline widened by half a lane on each side.
constexpr double kInfinity = std::numeric_limits<double>::infinity();

struct LaneBox {
  std::int64_t lane_id = 0;
  std::array<double, 4> bbox{};
};

// Lane centrelines: each road carries one lane per direction, `offset_m` to the
// right of its travel direction; nodes every <= 5 m, ways of <= 10 nodes
// chained by predecessor / successor. `boxes` gets one entry per way, in order.
std::string VectorMapXml(const World& world, double offset_m, int city_id,
                         std::vector<LaneBox>* boxes) {
  // A lane centre `offset_m` from the road's centreline, beside a lane as
  // wide the other way: the lane is offset_m wide.
  const double half_lane_m = 0.5 * offset_m;
  std::string nodes, ways;
  int next_node = 0;
  std::int64_t next_lane = static_cast<std::int64_t>(city_id) * 1000;
  for (const Road& road : world.roads) {
    for (int direction = 0; direction < 2; ++direction) {
      std::vector<geom::Point2> line = road.centerline_m;
      if (direction == 1) std::reverse(line.begin(), line.end());
      std::vector<geom::Point2> lane;
      for (std::size_t i = 0; i + 1 < line.size(); ++i) {
        const geom::Point2 d = line[i + 1] - line[i];
        const double length = d.norm();
        if (length < 1e-9) continue;
        const geom::Point2 right(d.y() / length, -d.x() / length);
        const int steps = std::max(1, static_cast<int>(std::ceil(length / 5.0)));
        for (int s = 0; s < steps; ++s)
          lane.push_back(line[i] + d * (static_cast<double>(s) / steps) + right * offset_m);
        if (i + 2 == line.size()) lane.push_back(line[i + 1] + right * offset_m);
      }
      if (lane.size() < 2) continue;
      std::vector<int> ids;
      for (const geom::Point2& p : lane) {
        nodes += "<node id=\"" + std::to_string(next_node) + "\" x=\"" + FormatCoordinate(p.x()) +
                 "\" y=\"" + FormatCoordinate(p.y()) + "\" />\n";
        ids.push_back(next_node++);
      }
      const std::size_t num_ways = (ids.size() - 1 + 8) / 9;
      for (std::size_t w = 0; w < num_ways; ++w) {
        const std::int64_t lane_id = next_lane + static_cast<std::int64_t>(w);
        ways += "<way lane_id=\"" + std::to_string(lane_id) + "\">\n";
        ways += "<tag k=\"has_traffic_control\" v=\"False\" />\n";
        ways += "<tag k=\"turn_direction\" v=\"NONE\" />\n";
        ways += "<tag k=\"is_intersection\" v=\"False\" />\n";
        ways += "<tag k=\"l_neighbor_id\" v=\"None\" />\n";
        ways += "<tag k=\"r_neighbor_id\" v=\"None\" />\n";
        const std::size_t first = w * 9, last = std::min(ids.size() - 1, first + 9);
        LaneBox box{lane_id, {kInfinity, kInfinity, -kInfinity, -kInfinity}};
        for (std::size_t n = first; n <= last; ++n) {
          ways += "<nd ref=\"" + std::to_string(ids[n]) + "\" />\n";
          // The node as written (3 decimals), so a reader's box holds it.
          const geom::Point2& q = lane[n];
          const double x = std::stod(FormatCoordinate(q.x())), y = std::stod(FormatCoordinate(q.y()));
          box.bbox = {std::min(box.bbox[0], x - half_lane_m), std::min(box.bbox[1], y - half_lane_m),
                      std::max(box.bbox[2], x + half_lane_m), std::max(box.bbox[3], y + half_lane_m)};
        }
        boxes->push_back(box);
        if (w > 0) ways += "<tag k=\"predecessor\" v=\"" + std::to_string(lane_id - 1) + "\" />\n";
        if (w + 1 < num_ways)
          ways += "<tag k=\"successor\" v=\"" + std::to_string(lane_id + 1) + "\" />\n";
        ways += "</way>\n";
      }
      next_lane += static_cast<std::int64_t>(num_ways) + 1;
    }
  }
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<ArgoverseVectorMap>\n" + nodes + ways +
         "</ArgoverseVectorMap>\n";
}

void WriteCityMaps(const fs::path& map_dir, const CityInfo& city, const World& world,
                   double lane_offset_m, Totals* totals) {
  // 1 m per pixel with a 30 m margin; pixel (col, row) = city (x, y) - (x0, y0).
  const double x0 = std::floor(world.min_m.x()) - 30.0;
  const double y0 = std::floor(world.min_m.y()) - 30.0;
  const int cols = static_cast<int>(std::ceil(world.max_m.x()) + 30.0 - x0) + 1;
  const int rows = static_cast<int>(std::ceil(world.max_m.y()) + 30.0 - y0) + 1;
  std::vector<std::uint8_t> drivable(static_cast<std::size_t>(rows) * cols, 0);
  for (const MapFeature& feature : world.features)
    if (feature.layer == MapLayer::kDrivableArea && feature.valid)
      FillPolygonPixels(feature.polygon, x0, y0, rows, cols, &drivable);
  const std::string prefix = std::string(city.name) + "_" + std::to_string(city.id) + "_";
  const std::string date = std::string(kMapDate);
  WriteBytes(map_dir / (prefix + "driveable_area_mat_" + date + ".npy"),
             EncodeNpy("|u1", rows, cols, drivable), totals);
  const std::vector<double> se2 = {1.0, 0.0, -x0, 0.0, 1.0, -y0, 0.0, 0.0, 1.0};
  WriteBytes(map_dir / (prefix + "npyimage_to_city_se2_" + date + ".npy"),
             EncodeNpy("<f8", 3, 3, AsBytes(se2)), totals);
  // The synthetic ground is the plane z = 0 of the city frame.
  const std::vector<double> ground(static_cast<std::size_t>(rows) * cols, 0.0);
  WriteBytes(map_dir / (prefix + "ground_height_mat_" + date + ".npy"),
             EncodeNpy("<f8", rows, cols, AsBytes(ground)), totals);
  std::vector<LaneBox> lanes;
  const std::string xml = VectorMapXml(world, lane_offset_m, city.id, &lanes);
  WriteFileAtomic(map_dir / ("pruned_argoverse_" + prefix + "vector_map.xml"), xml);
  totals->Add(xml.size());
  // What ArgoverseMap() also loads at construction: per lane segment (table
  // row i) its polygon's bounding box, and row -> lane_id ({"0": id, ...}).
  std::vector<double> table;
  std::string json = "{";
  for (std::size_t i = 0; i < lanes.size(); ++i) {
    table.insert(table.end(), lanes[i].bbox.begin(), lanes[i].bbox.end());
    json += (i > 0 ? ", \"" : "\"") + std::to_string(i) + "\": " + std::to_string(lanes[i].lane_id);
  }
  json += "}";
  WriteBytes(map_dir / (prefix + "halluc_bbox_table.npy"),
             EncodeNpy("<f8", static_cast<int>(lanes.size()), 4, AsBytes(table)), totals);
  WriteFileAtomic(map_dir / (prefix + "tableidx_to_laneid_map.json"), json);
  totals->Add(json.size());
}

// ---------------------------------------------------------------------------
// Images

std::array<std::uint8_t, 3> Rgb(int r, int g, int b) {
  return {static_cast<std::uint8_t>(r), static_cast<std::uint8_t>(g), static_cast<std::uint8_t>(b)};
}

struct SweepPoints {
  std::vector<Vector3d> world;
  std::vector<Surface> surface;
};

// A plausible frame: sky above the horizon, asphalt below, and the nearest
// sweep's returns splatted in by surface and depth, so boxes and walls show
// where the labels say they are.
void RenderImage(const CameraCal& cam, const geom::Rigid3& city_from_camera,
                 const SweepPoints& sweep, std::vector<std::uint8_t>* rgb) {
  const int w = cam.width_px, h = cam.height_px;
  rgb->assign(static_cast<std::size_t>(w) * h * 3, 0);
  const Eigen::Matrix3d r = city_from_camera.linear();
  for (int u = 0; u < w; ++u) {
    // City z of the ray through (u, v) is r20 (u-cx)/fx + r21 (v-cy)/fy + r22;
    // it changes sign at the horizon row.
    const double a = r(2, 0) * (u - cam.cx) / cam.fx + r(2, 2);
    const double horizon = std::abs(r(2, 1)) < 1e-9 ? -1e9 : cam.cy - cam.fy * a / r(2, 1);
    for (int v = 0; v < h; ++v) {
      std::uint8_t* px = rgb->data() + (static_cast<std::size_t>(v) * w + u) * 3;
      if (v < horizon) {
        px[0] = static_cast<std::uint8_t>(120 + v * 60 / h);
        px[1] = static_cast<std::uint8_t>(160 + v * 40 / h);
        px[2] = 215;
      } else {
        px[0] = px[1] = px[2] = 88;
      }
    }
  }
  const geom::Rigid3 camera_from_city = city_from_camera.inverse();
  for (std::size_t i = 0; i < sweep.world.size(); ++i) {
    const Vector3d p = camera_from_city * sweep.world[i];
    if (p.z() < 0.5) continue;
    const int u = static_cast<int>(cam.fx * p.x() / p.z() + cam.cx);
    const int v = static_cast<int>(cam.fy * p.y() / p.z() + cam.cy);
    if (u < 0 || v < 0 || u + 1 >= w || v + 1 >= h) continue;
    const int shade = std::clamp(static_cast<int>(255 - 3 * p.z()), 60, 255);
    std::array<std::uint8_t, 3> colour;
    switch (sweep.surface[i]) {
      case Surface::kGround: colour = Rgb(shade / 3, shade / 3, shade / 3); break;
      case Surface::kBox: colour = Rgb(shade, shade / 2, 30); break;
      case Surface::kBuilding: colour = Rgb(70, shade / 2, shade); break;
    }
    for (int dv = 0; dv < 2; ++dv)
      for (int du = 0; du < 2; ++du)
        std::memcpy(rgb->data() + (static_cast<std::size_t>(v + dv) * w + u + du) * 3, colour.data(), 3);
  }
}

// ---------------------------------------------------------------------------

void WriteLabels(const std::vector<Object>& objects,
                                       const std::vector<Box3>& boxes,
                                       const geom::Rigid3& city_from_ego, double ego_yaw_rad,
                                       double range_m, std::int64_t timestamp_ns,
                                       std::uint64_t seed, const std::string& log_id,
                                       const fs::path& path, Totals* totals, std::int64_t* count) {
  JsonStreamWriter json(path);
  json.compact = true;
  json.BeginArray();
  const geom::Rigid3 ego_from_city = city_from_ego.inverse();
  const Vector3d ego_xy = city_from_ego.translation();
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Box3& box = boxes[i];
    if (std::hypot(box.center_world.x() - ego_xy.x(), box.center_world.y() - ego_xy.y()) > range_m)
      continue;
    const Vector3d center = ego_from_city * box.center_world;
    const double yaw = box.yaw_rad - ego_yaw_rad;
    json.BeginObject();
    json.Key("center");
    json.BeginObject();
    json.FieldFloat("x", center.x());
    json.FieldFloat("y", center.y());
    json.FieldFloat("z", center.z());
    json.EndObject();
    json.Key("rotation");
    json.BeginObject();  // Argoverse stores {x, y, z, w}
    json.FieldFloat("x", 0.0);
    json.FieldFloat("y", 0.0);
    json.FieldFloat("z", std::sin(0.5 * yaw));
    json.FieldFloat("w", std::cos(0.5 * yaw));
    json.EndObject();
    json.FieldFloat("length", box.length_m);
    json.FieldFloat("width", box.width_m);
    json.FieldFloat("height", box.height_m);
    json.Field("track_label_uuid", Uuid(seed, log_id + "/track/" + std::to_string(i)));
    json.Field("timestamp", timestamp_ns);
    json.Field("label_class", ArgoverseClass(objects[i].kind));
    json.Field("occlusion", 0);
    json.EndObject();
    ++*count;
  }
  json.EndArray();
  totals->Add(json.Finish());
}

}  // namespace

ArgoverseSynthReport WriteArgoverseDataset(const ArgoverseSynthOptions& options) {
  if (options.num_logs < 0 || options.frames_per_log < 1 || options.splits.empty())
    throw std::runtime_error("argoverse synth: need frames >= 1, logs >= 0 and a split");
  const auto start_time = std::chrono::steady_clock::now();
  const fs::path out = options.output_dir;
  fs::create_directories(out);
  ArgoverseSynthReport report;
  Totals totals;

  const EgoPathOptions path_defaults;
  const double duration_s = options.frames_per_log * 0.1 + 0.5;
  std::map<int, World> worlds;  // by city index, built when first used
  for (int c = 0; c < std::min<int>(options.num_logs, 2); ++c) {
    const CityInfo& city = kCities[c];
    worlds.emplace(c, BuildWorld(LocationOptions(city.name), SubSeed(options.seed, city.name)));
    WriteCityMaps(out / "map_files", city, worlds.at(c), path_defaults.lane_offset_m, &totals);
  }

  const BeamModel model = ArgoverseBeamModel(options.lidar_rays);
  BeamModel up_model = model, down_model = model;
  up_model.beams.clear();
  down_model.beams.clear();
  for (const Beam& beam : model.beams) (beam.lidar == 0 ? up_model : down_model).beams.push_back(beam);

  std::vector<std::uint8_t> rgb;
  for (int log_index = 0; log_index < options.num_logs; ++log_index) {
    const int city_index = log_index % 2;
    const CityInfo& city = kCities[city_index];
    const World& world = worlds.at(city_index);
    const std::string split = options.splits[log_index % options.splits.size()];
    const std::string log_id = Uuid(options.seed, "argoverse-log-" + std::to_string(log_index));
    const fs::path dir = out / split / log_id;
    const std::uint64_t log_seed = SubSeed(options.seed, log_id);
    Rng rng(SubSeed(log_seed, "timing"));

    EgoPathOptions path_options;
    path_options.min_length_m = std::max(300.0, path_options.speed_mps * duration_s + 100.0);
    const EgoPath path = PlanEgoPath(world, path_options, SubSeed(log_seed, "path"));
    ObjectOptions object_options;
    object_options.duration_s = duration_s;
    const std::vector<Object> objects = PlaceObjects(world, path, object_options, SubSeed(log_seed, "objects"));
    const LogCalibration cal = MakeCalibration(options.seed, log_index);

    WriteCalibration(dir / "vehicle_calibration_info.json", cal, &totals);
    {
      const std::string text = "{\"city_name\": \"" + std::string(city.name) + "\"}";
      WriteFileAtomic(dir / "city_info.json", text);
      totals.Add(text.size());
    }

    const std::int64_t log_start_ns = kFirstLogStartNs +
                                      static_cast<std::int64_t>(log_index) * 7'200'000'000'000 +
                                      static_cast<std::int64_t>(rng.Below(1'000'000)) * 1000;
    std::vector<std::int64_t> sweep_ns(options.frames_per_log);
    for (int k = 0; k < options.frames_per_log; ++k)
      sweep_ns[k] = log_start_ns + k * kSweepPeriodNs + rng.Below(100'001) - 50'000;  // +-50 us
    // Ring camera streams: a phase per camera within +-8 ms of the sweeps and
    // +-1.5 ms jitter per frame, so the nearest image is within 10 ms.
    std::vector<std::int64_t> phase_ns;
    for (std::size_t c = 0; c < cal.cameras.size(); ++c)
      phase_ns.push_back(rng.Below(16'000'001) - 8'000'000);
    // One (sweep, camera) pair per log without an image in time.
    int drop_sweep = -1, drop_camera = -1;
    if (options.drop_one_image_per_log) {
      drop_sweep = rng.Below(options.frames_per_log);
      do drop_camera = rng.Below(static_cast<int>(cal.cameras.size()));
      while (cal.cameras[drop_camera].stereo);
    }

    for (int k = 0; k < options.frames_per_log; ++k) {
      const std::string ts = std::to_string(sweep_ns[k]);
      const double time_s = static_cast<double>(sweep_ns[k] - log_start_ns) * 1e-9;
      const Pose2 pose2 = EgoPoseAt(path, time_s);
      geom::Rigid3 city_from_ego = ToRigid3(pose2);
      city_from_ego.translation().z() += kEgoOriginHeightM;
      WritePose(dir / "poses" / ("city_SE3_egovehicle_" + ts + ".json"), city_from_ego, &totals);

      const std::vector<Box3> boxes = BoxesAt(objects, time_s);
      WriteLabels(objects, boxes, city_from_ego, pose2.yaw_rad, options.annotation_range_m,
                   sweep_ns[k], options.seed, log_id,
                   dir / "per_sweep_annotations_amodal" / ("tracked_object_labels_" + ts + ".json"),
                   &totals, &report.annotations);

      std::vector<LidarPoint> points =
          CastSweep(world, boxes, city_from_ego * cal.ego_from_up_lidar, up_model);
      std::vector<LidarPoint> down =
          CastSweep(world, boxes, city_from_ego * cal.ego_from_down_lidar_upright, down_model);
      points.insert(points.end(), down.begin(), down.end());
      const geom::Rigid3 ego_from_city = city_from_ego.inverse();
      std::vector<Eigen::Vector3f> xyz(points.size());
      std::vector<std::uint8_t> intensity(points.size());
      std::vector<std::uint16_t> laser(points.size());
      SweepPoints sweep;
      sweep.world.reserve(points.size());
      for (std::size_t i = 0; i < points.size(); ++i) {
        xyz[i] = (ego_from_city * points[i].point_world).cast<float>();
        intensity[i] = static_cast<std::uint8_t>(std::clamp(points[i].intensity, 0.0f, 255.0f));
        laser[i] = static_cast<std::uint16_t>(points[i].ring);
        sweep.world.push_back(points[i].point_world);
        sweep.surface.push_back(points[i].surface);
      }
      WriteBytes(dir / "lidar" / ("PC_" + ts + ".ply"), EncodePly(xyz, intensity, laser), &totals);
      report.lidar_points += static_cast<std::int64_t>(points.size());
      ++report.sweeps;

      // The images of this sweep's slot: frames 3k-1, 3k, 3k+1 of each stream
      // (the first sweep also gets 3k-1, the last 3k+1, so every sweep has
      // neighbours on both sides).
      for (std::size_t c = 0; c < cal.cameras.size(); ++c) {
        const CameraCal& cam = cal.cameras[c];
        if (cam.stereo) continue;
        for (int j = 3 * k - 1; j <= 3 * k + 1; ++j) {
          const std::int64_t jitter = rng.Below(3'000'001) - 1'500'000;
          if (j == 3 * k && k == drop_sweep && static_cast<int>(c) == drop_camera) {
            ++report.dropped_images;
            continue;
          }
          const std::int64_t image_ns = log_start_ns + phase_ns[c] + j * kCameraPeriodNs + jitter;
          const double image_s = static_cast<double>(image_ns - log_start_ns) * 1e-9;
          geom::Rigid3 city_from_ego_image = ToRigid3(EgoPoseAt(path, std::max(0.0, image_s)));
          city_from_ego_image.translation().z() += kEgoOriginHeightM;
          RenderImage(cam, city_from_ego_image * cam.ego_from_camera, sweep, &rgb);
          const std::vector<std::uint8_t> jpeg =
              imageio::EncodeJpegRgb(rgb, cam.width_px, cam.height_px, options.jpeg_quality);
          WriteBytes(dir / cam.name / (cam.name + "_" + std::to_string(image_ns) + ".jpg"), jpeg,
                     &totals);
          ++report.images;
        }
      }
    }
    ++report.logs;
  }
  report.files = totals.files;
  report.bytes = totals.bytes;
  report.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_time).count();
  return report;
}

}  // namespace bev::synth
