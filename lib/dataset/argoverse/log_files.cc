#include "dataset/argoverse/log_files.h"

#include <simdjson.h>

#include <array>
#include <cmath>
#include <optional>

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

namespace {

// The per-sweep label files, read once per sweep, go through simdjson's DOM
// (nlohmann spent ~200 instructions a byte on them), with nlohmann's field
// rules kept: the last of duplicate keys wins, integers are numbers too, and
// the errors name file, record and field as the other readers' do.
namespace dom = simdjson::dom;

// The value of the last `field` of `object` (as nlohmann keeps the last of
// duplicate keys).
std::optional<dom::element> LastField(const dom::object& object, std::string_view field) {
  std::optional<dom::element> found;
  for (const dom::key_value_pair& entry : object)
    if (entry.key == field) found = entry.value;
  return found;
}

dom::element Require(const dom::element& record, const char* field, const Where& where) {
  dom::object object;
  if (record.get_object().get(object))
    throw InputError(where.file, where.record, field, "record is not an object");
  const std::optional<dom::element> value = LastField(object, field);
  if (!value) throw InputError(where.file, where.record, field, "missing");
  return *value;
}

bool IsInteger(const dom::element& value) { return value.is_int64() || value.is_uint64(); }

// The number as nlohmann's get<double>() gives it: the value converted.
double RequireNumber(const dom::element& record, const char* field, const Where& where) {
  const dom::element value = Require(record, field, where);
  double number = 0;
  if (value.is_int64())
    number = static_cast<double>(value.get_int64().value_unsafe());
  else if (value.is_uint64())
    number = static_cast<double>(value.get_uint64().value_unsafe());
  else if (value.is_double())
    number = value.get_double().value_unsafe();
  else
    throw InputError(where.file, where.record, field, "expected a number");
  if (!std::isfinite(number)) throw InputError(where.file, where.record, field, "not a finite number");
  return number;
}

std::string RequireString(const dom::element& record, const char* field, const Where& where) {
  std::string_view text;
  if (Require(record, field, where).get_string().get(text))
    throw InputError(where.file, where.record, field, "expected a string");
  return std::string(text);
}

// An integer as nlohmann's get<T>() gives it: cast from its int64 or uint64.
template <typename T>
T IntegerAs(const dom::element& value) {
  return value.is_int64() ? static_cast<T>(value.get_int64().value_unsafe())
                          : static_cast<T>(value.get_uint64().value_unsafe());
}

}  // namespace

std::vector<TrackedObject> ParseTrackedObjects(std::string_view json_text,
                                               const std::filesystem::path& source) {
  thread_local dom::parser parser;
  const simdjson::padded_string padded(json_text);
  dom::element root;
  if (const simdjson::error_code error = parser.parse(padded).get(root))
    throw InputError(source, std::string("invalid JSON: ") + simdjson::error_message(error) +
                                 (error == simdjson::NUMBER_ERROR ? " (malformed, or overflow)" : ""));
  dom::array records;
  if (root.get_array().get(records)) throw InputError(source, "expected a JSON list of objects");
  std::vector<TrackedObject> objects;
  objects.reserve(records.size());
  std::size_t i = 0;
  for (const dom::element record : records) {
    const Where where{source, std::to_string(i)};
    TrackedObject object;
    const dom::element center = Require(record, "center", where);
    object.center_ego = {RequireNumber(center, "x", where), RequireNumber(center, "y", where),
                         RequireNumber(center, "z", where)};
    const dom::element rotation = Require(record, "rotation", where);
    // Stored {x, y, z, w}; Eigen's constructor takes (w, x, y, z).
    const scene::ValueSource from{source, std::to_string(i)};
    scene::ValidateTranslation(object.center_ego.data(), 3, from, "center");
    const Eigen::Quaterniond q(RequireNumber(rotation, "w", where), RequireNumber(rotation, "x", where),
                               RequireNumber(rotation, "y", where), RequireNumber(rotation, "z", where));
    scene::ValidatedQuaternion({q.w(), q.x(), q.y(), q.z()}, from, "rotation");
    object.ego_from_object = q.normalized();  // as before the check: same bytes
    object.length_m = RequireNumber(record, "length", where);
    object.width_m = RequireNumber(record, "width", where);
    object.height_m = RequireNumber(record, "height", where);
    for (const auto& [field, value] : {std::pair{"length", object.length_m},
                                       std::pair{"width", object.width_m},
                                       std::pair{"height", object.height_m}})
      scene::ValidateBoxSize(value, from, field);
    object.label_class = RequireString(record, "label_class", where);
    const dom::object fields = record.get_object().value_unsafe();  // an object: Require said so
    if (const std::optional<dom::element> uuid = LastField(fields, "track_label_uuid")) {
      std::string_view text;
      if (uuid->get_string().get(text)) throw InputError(source, i, "track_label_uuid", "expected a string");
      object.track_label_uuid = std::string(text);
    }
    if (const std::optional<dom::element> timestamp = LastField(fields, "timestamp")) {
      if (!IsInteger(*timestamp)) throw InputError(source, i, "timestamp", "expected an integer");
      object.timestamp_ns = IntegerAs<std::int64_t>(*timestamp);
    }
    if (const std::optional<dom::element> occlusion = LastField(fields, "occlusion");
        occlusion && !occlusion->is_null()) {
      if (!IsInteger(*occlusion)) throw InputError(source, i, "occlusion", "expected an integer");
      object.occlusion = IntegerAs<int>(*occlusion);
    }
    objects.push_back(std::move(object));
    ++i;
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
