#include "synth/lidar_sim.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "core/check.h"

namespace bev::synth {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kBoxInset_m = 0.002;
constexpr int kAzimuthBins = 1440;

double Cross(const Vector2d& a, const Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// Even-odd point in ring (the footprints are simple, so this is exact).
bool InRing(const geom::Ring& ring, const Vector2d& p) {
  bool inside = false;
  for (std::size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
    const Vector2d& a = ring[i];
    const Vector2d& b = ring[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) &&
        p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y()))
      inside = !inside;
  }
  return inside;
}

// Ray o + t d with |d| = 1. Each Hit* lowers *best_t and sets *normal when it
// finds a hit with t in (t_min, *best_t).
bool HitBox(const Box3& box, const Vector3d& o, const Vector3d& d, double t_min, double* best_t,
            Vector3d* normal) {
  const double c = std::cos(box.yaw_rad), s = std::sin(box.yaw_rad);
  const Vector3d rel = o - box.center_world;
  const Vector3d ol(c * rel.x() + s * rel.y(), -s * rel.x() + c * rel.y(), rel.z());
  const Vector3d dl(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
  const Vector3d half(0.5 * box.length_m, 0.5 * box.width_m, 0.5 * box.height_m);
  double t_enter = -kInf, t_exit = kInf;
  int enter_axis = -1;
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(dl[axis]) < 1e-15) {
      if (std::abs(ol[axis]) > half[axis]) return false;
      continue;
    }
    double t0 = (-half[axis] - ol[axis]) / dl[axis];
    double t1 = (half[axis] - ol[axis]) / dl[axis];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > t_enter) t_enter = t0, enter_axis = axis;
    t_exit = std::min(t_exit, t1);
  }
  // A ray starting inside a box sees nothing of it (no such rays here).
  if (enter_axis < 0 || t_enter > t_exit || t_enter <= t_min || t_enter >= *best_t) return false;
  *best_t = t_enter;
  Vector3d n_local = Vector3d::Zero();
  n_local[enter_axis] = dl[enter_axis] > 0 ? -1.0 : 1.0;
  *normal = Vector3d(c * n_local.x() - s * n_local.y(), s * n_local.x() + c * n_local.y(),
                     n_local.z());
  return true;
}

bool HitBuilding(const Building& b, const Vector3d& o, const Vector3d& d, double t_min,
                 double* best_t, Vector3d* normal) {
  bool hit = false;
  const Vector2d o2(o.x(), o.y()), d2(d.x(), d.y());
  const std::size_t n = b.footprint.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Vector2d& a = b.footprint[i];
    const Vector2d e = b.footprint[(i + 1) % n] - a;
    const double denom = Cross(d2, e);
    if (std::abs(denom) < 1e-15) continue;
    const Vector2d ao = a - o2;
    const double t = Cross(ao, e) / denom;
    const double u = Cross(ao, d2) / denom;
    if (u < 0.0 || u > 1.0 || t <= t_min || t >= *best_t) continue;
    const double z = o.z() + t * d.z();
    if (z < 0.0 || z > b.height_m) continue;
    *best_t = t;
    Vector2d n2 = Vector2d(e.y(), -e.x()).normalized();
    if (n2.dot(d2) > 0) n2 = -n2;
    *normal = Vector3d(n2.x(), n2.y(), 0.0);
    hit = true;
  }
  if (d.z() != 0.0) {
    const double t = (b.height_m - o.z()) / d.z();
    if (t > t_min && t < *best_t && InRing(b.footprint, o2 + t * d2)) {
      *best_t = t;
      *normal = Vector3d(0, 0, d.z() < 0 ? 1.0 : -1.0);
      hit = true;
    }
  }
  return hit;
}

bool HitGround(const Vector3d& o, const Vector3d& d, double t_min, double* best_t,
               Vector3d* normal) {
  if (d.z() >= 0.0) return false;
  const double t = -o.z() / d.z();
  if (t <= t_min || t >= *best_t) return false;
  *best_t = t;
  *normal = Vector3d::UnitZ();
  return true;
}

RayHit MakeHit(const Vector3d& o, const Vector3d& d, double t, Surface surface, int index,
               const Vector3d& normal) {
  RayHit hit;
  hit.range_m = t;
  hit.surface = surface;
  hit.index = index;
  hit.point_world = o + t * d;
  if (surface == Surface::kGround) hit.point_world.z() = 0.0;
  hit.normal_world = normal;
  return hit;
}

// Centre and radius of a circle holding the footprint, world x-y.
void BoundingCircle(const geom::Ring& ring, Vector2d* center, double* radius) {
  Vector2d lo = ring[0], hi = ring[0];
  for (const Vector2d& p : ring) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  *center = 0.5 * (lo + hi);
  *radius = 0.0;
  for (const Vector2d& p : ring) *radius = std::max(*radius, (p - *center).norm());
}

int AzimuthBin(double azimuth_rad) {
  const double turns = azimuth_rad / (2 * std::numbers::pi);
  const double frac = turns - std::floor(turns);
  return std::min(kAzimuthBins - 1, static_cast<int>(frac * kAzimuthBins));
}

}  // namespace

BeamModel NuScenesBeamModel(int target_rays) {
  BeamModel model;
  constexpr double kDeg = std::numbers::pi / 180.0;
  for (int i = 0; i < 32; ++i)
    model.beams.push_back(Beam{(-30.67 + i * (41.34 / 31.0)) * kDeg, i, 0});
  model.azimuth_steps = std::max(1, (target_rays + 16) / 32);
  model.max_range_m = 100.0;
  return model;
}

BeamModel ArgoverseBeamModel(int target_rays) {
  BeamModel model;
  constexpr double kDeg = std::numbers::pi / 180.0;
  // Even beams from the lower lidar (1), odd from the upper (0): each covers the
  // whole elevation range and the two interleave.
  for (int i = 0; i < 64; ++i)
    model.beams.push_back(Beam{(-25.0 + i * (40.0 / 63.0)) * kDeg, i / 2, i % 2 == 0 ? 1 : 0});
  model.azimuth_steps = std::max(1, (target_rays + 32) / 64);
  model.max_range_m = 200.0;
  return model;
}

std::optional<RayHit> CastRay(const World& world, std::span<const Box3> boxes,
                              const Eigen::Vector3d& origin_world,
                              const Eigen::Vector3d& direction_world, double min_range_m,
                              double max_range_m) {
  const Vector3d d = direction_world.normalized();
  double best = std::nextafter(max_range_m, kInf);  // t == max_range counts
  Vector3d normal;
  Surface surface = Surface::kGround;
  int index = -1;
  if (HitGround(origin_world, d, min_range_m, &best, &normal)) surface = Surface::kGround;
  for (int i = 0; i < static_cast<int>(boxes.size()); ++i)
    if (HitBox(boxes[i], origin_world, d, min_range_m, &best, &normal))
      surface = Surface::kBox, index = i;
  for (int i = 0; i < static_cast<int>(world.buildings.size()); ++i)
    if (HitBuilding(world.buildings[i], origin_world, d, min_range_m, &best, &normal))
      surface = Surface::kBuilding, index = i;
  if (!(best <= max_range_m)) return std::nullopt;
  return MakeHit(origin_world, d, best, surface, index, normal);
}

std::vector<LidarPoint> CastSweep(const World& world, std::span<const Box3> boxes,
                                  const geom::Rigid3& world_from_sensor, const BeamModel& model) {
  const Vector3d origin = world_from_sensor.translation();
  const Vector2d origin2(origin.x(), origin.y());
  // Azimuth culling: every box or building within range is listed in the world
  // azimuth bins its bounding circle spans (plus one bin each side); a ray then
  // tests only the candidates of its bin. Exact, because a ray can only hit
  // what its x-y projection crosses.
  std::vector<std::vector<int>> bin_boxes(kAzimuthBins), bin_buildings(kAzimuthBins);
  auto enlist = [&](const Vector2d& center, double radius, int index,
                    std::vector<std::vector<int>>* bins) {
    const Vector2d rel = center - origin2;
    const double dist = rel.norm();
    if (dist - radius > model.max_range_m) return;
    if (dist <= radius + 1e-6) {
      for (auto& bin : *bins) bin.push_back(index);
      return;
    }
    const double half = std::asin(std::min(1.0, radius / dist));
    const double mid = std::atan2(rel.y(), rel.x());
    const int first = AzimuthBin(mid - half) - 1;
    const int span = static_cast<int>(std::ceil(2 * half / (2 * std::numbers::pi) * kAzimuthBins)) + 3;
    for (int k = 0; k < std::min(span, kAzimuthBins); ++k)
      (*bins)[((first + k) % kAzimuthBins + kAzimuthBins) % kAzimuthBins].push_back(index);
  };
  for (int i = 0; i < static_cast<int>(boxes.size()); ++i) {
    const Box3& b = boxes[i];
    enlist(Vector2d(b.center_world.x(), b.center_world.y()),
           0.5 * std::hypot(b.length_m, b.width_m), i, &bin_boxes);
  }
  for (int i = 0; i < static_cast<int>(world.buildings.size()); ++i) {
    Vector2d center;
    double radius = 0;
    BoundingCircle(world.buildings[i].footprint, &center, &radius);
    enlist(center, radius, i, &bin_buildings);
  }

  const geom::Rigid3 sensor_from_world = world_from_sensor.inverse();
  const Eigen::Matrix3d rotation = world_from_sensor.linear();
  std::vector<LidarPoint> points;
  points.reserve(model.beams.size() * static_cast<std::size_t>(model.azimuth_steps) / 2);
  for (int step = 0; step < model.azimuth_steps; ++step) {
    const double azimuth = 2 * std::numbers::pi * step / model.azimuth_steps;
    for (const Beam& beam : model.beams) {
      const Vector3d d_sensor(std::cos(beam.elevation_rad) * std::cos(azimuth),
                              std::cos(beam.elevation_rad) * std::sin(azimuth),
                              std::sin(beam.elevation_rad));
      const Vector3d d = (rotation * d_sensor).normalized();
      double best = std::nextafter(model.max_range_m, kInf);
      Vector3d normal;
      Surface surface = Surface::kGround;
      int index = -1;
      HitGround(origin, d, model.min_range_m, &best, &normal);
      const int bin = AzimuthBin(std::atan2(d.y(), d.x()));
      for (const int i : bin_boxes[bin])
        if (HitBox(boxes[i], origin, d, model.min_range_m, &best, &normal))
          surface = Surface::kBox, index = i;
      for (const int i : bin_buildings[bin])
        if (HitBuilding(world.buildings[i], origin, d, model.min_range_m, &best, &normal))
          surface = Surface::kBuilding, index = i;
      if (!(best <= model.max_range_m)) continue;
      const RayHit hit = MakeHit(origin, d, best, surface, index, normal);
      LidarPoint p;
      p.point_world = hit.point_world;
      if (surface == Surface::kBox) p.point_world -= kBoxInset_m * hit.normal_world;
      p.point_sensor = sensor_from_world * p.point_world;
      p.surface = surface;
      p.surface_index = index;
      p.ring = beam.ring;
      p.lidar = beam.lidar;
      // Deterministic stand-in reflectivities: asphalt dark, cars bright.
      p.intensity = surface == Surface::kGround ? 6.0f
                    : surface == Surface::kBox  ? 40.0f + static_cast<float>(index % 8)
                                                : 20.0f + static_cast<float>(index % 10);
      points.push_back(p);
    }
  }
  return points;
}

double VisibleFraction(const World& world, std::span<const Box3> boxes, int box_index,
                       const Eigen::Vector3d& origin_world) {
  BEV_CHECK(box_index >= 0 && box_index < static_cast<int>(boxes.size()));
  const Box3& box = boxes[box_index];
  const double c = std::cos(box.yaw_rad), s = std::sin(box.yaw_rad);
  int visible = 0, total = 0;
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int k = -1; k <= 1; ++k) {
        const double x = i * box.length_m / 3.0, y = j * box.width_m / 3.0, z = k * box.height_m / 3.0;
        const Vector3d target = box.center_world + Vector3d(c * x - s * y, s * x + c * y, z);
        const Vector3d delta = target - origin_world;
        const double dist = delta.norm();
        const Vector3d d = delta / dist;
        double best = dist;
        Vector3d normal;
        bool blocked = false;
        for (int b = 0; b < static_cast<int>(boxes.size()) && !blocked; ++b)
          if (b != box_index) blocked = HitBox(boxes[b], origin_world, d, 0.0, &best, &normal);
        for (std::size_t b = 0; b < world.buildings.size() && !blocked; ++b)
          blocked = HitBuilding(world.buildings[b], origin_world, d, 0.0, &best, &normal);
        visible += blocked ? 0 : 1;
        ++total;
      }
  return static_cast<double>(visible) / total;
}

int VisibilityBin(double visible_fraction) {
  if (visible_fraction < 0.4) return 1;
  if (visible_fraction < 0.6) return 2;
  if (visible_fraction < 0.8) return 3;
  return 4;
}

}  // namespace bev::synth
