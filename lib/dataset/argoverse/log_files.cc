#include "dataset/argoverse/log_files.h"

#include <array>

#include "dataset/class_tables.h"
#include "core/files.h"
#include "core/input_error.h"
#include "dataset/argoverse/json_fields.h"
#include "scene/validate.h"

namespace bev::dataset::argoverse {
namespace {

using internal::Where;
using nlohmann::json;

}  // namespace

geom::Rigid3 ParseCityFromEgo(std::string_view json_text, const std::filesystem::path& source) {
  const json root = internal::ParseJson(json_text, source);
  const Where where{source, ""};
  const std::vector<double> q = internal::RequireNumbers(root, "rotation", 4, where);
  const std::vector<double> t = internal::RequireNumbers(root, "translation", 3, where);
  const scene::ValueSource from{source, ""};
  scene::ValidatedQuaternion({q[0], q[1], q[2], q[3]}, from, "rotation");
  scene::ValidateTranslation(t.data(), 3, from, "translation");
  return geom::MakeRigid3({q[0], q[1], q[2], q[3]}, Eigen::Vector3d(t[0], t[1], t[2]));
}

geom::Rigid3 ReadCityFromEgo(const std::filesystem::path& path) {
  return ParseCityFromEgo(ReadFileText(path), path);
}

std::string ReadCityName(const std::filesystem::path& path) {
  const json root = internal::ParseJson(ReadFileText(path), path);
  std::string city = internal::RequireString(root, "city_name", Where{path, ""});
  if (!IsPlainFileName(city)) throw InputError(path, "", "city_name", "empty or not a plain name");
  return city;
}

std::vector<TrackedObject> ParseTrackedObjects(std::string_view json_text,
                                               const std::filesystem::path& source) {
  const json root = internal::ParseJson(json_text, source);
  if (!root.is_array()) throw InputError(source, "expected a JSON list of objects");
  std::vector<TrackedObject> objects;
  objects.reserve(root.size());
  for (std::size_t i = 0; i < root.size(); ++i) {
    const json& record = root[i];
    const Where where{source, std::to_string(i)};
    TrackedObject object;
    const json& center = internal::Require(record, "center", where);
    object.center_ego = {internal::RequireNumber(center, "x", where),
                         internal::RequireNumber(center, "y", where),
                         internal::RequireNumber(center, "z", where)};
    const json& rotation = internal::Require(record, "rotation", where);
    // Stored {x, y, z, w}; Eigen's constructor takes (w, x, y, z).
    const scene::ValueSource from{source, std::to_string(i)};
    scene::ValidateTranslation(object.center_ego.data(), 3, from, "center");
    const Eigen::Quaterniond q(internal::RequireNumber(rotation, "w", where),
                               internal::RequireNumber(rotation, "x", where),
                               internal::RequireNumber(rotation, "y", where),
                               internal::RequireNumber(rotation, "z", where));
    scene::ValidatedQuaternion({q.w(), q.x(), q.y(), q.z()}, from, "rotation");
    object.ego_from_object = q.normalized();  // as before the check: same bytes
    object.length_m = internal::RequireNumber(record, "length", where);
    object.width_m = internal::RequireNumber(record, "width", where);
    object.height_m = internal::RequireNumber(record, "height", where);
    for (const auto& [field, value] : {std::pair{"length", object.length_m},
                                       std::pair{"width", object.width_m},
                                       std::pair{"height", object.height_m}})
      scene::ValidateBoxSize(value, from, field);
    object.label_class = internal::RequireString(record, "label_class", where);
    if (const auto it = record.find("track_label_uuid"); it != record.end()) {
      if (!it->is_string()) throw InputError(source, i, "track_label_uuid", "expected a string");
      object.track_label_uuid = it->get<std::string>();
    }
    if (const auto it = record.find("timestamp"); it != record.end()) {
      if (!it->is_number_integer()) throw InputError(source, i, "timestamp", "expected an integer");
      object.timestamp_ns = it->get<std::int64_t>();
    }
    if (const auto it = record.find("occlusion"); it != record.end() && !it->is_null()) {
      if (!it->is_number_integer()) throw InputError(source, i, "occlusion", "expected an integer");
      object.occlusion = it->get<int>();
    }
    objects.push_back(std::move(object));
  }
  return objects;
}

std::vector<TrackedObject> ReadTrackedObjects(const std::filesystem::path& path) {
  return ParseTrackedObjects(ReadFileText(path), path);
}

int ArgoverseClassIndex(std::string_view label_class) {
  static constexpr std::array<std::pair<std::string_view, std::string_view>, 11> kMapping = {{
      {"VEHICLE", "vehicle"},
      {"EMERGENCY_VEHICLE", "vehicle"},
      {"PEDESTRIAN", "pedestrian"},
      {"LARGE_VEHICLE", "large_vehicle"},
      {"BICYCLE", "bicycle"},
      {"BICYCLIST", "bicycle"},
      {"BUS", "bus"},
      {"TRAILER", "trailer"},
      {"MOTORCYCLE", "motorcycle"},
      {"MOTORCYCLIST", "motorcycle"},
      {"MOPED", "motorcycle"},
  }};
  for (const auto& [argoverse, ours] : kMapping)
    if (argoverse == label_class) return kArgoverseClasses.IndexOf(ours);
  return -1;
}

}  // namespace bev::dataset::argoverse
