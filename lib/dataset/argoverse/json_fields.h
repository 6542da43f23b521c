#pragma once

// Private to the Argoverse readers: field access that throws InputError naming
// file, record and field.

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/input_error.h"

namespace bev::dataset::argoverse::internal {

struct Where {
  const std::filesystem::path& file;
  std::string record;
};

inline nlohmann::json ParseJson(std::string_view text, const std::filesystem::path& source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for a number beyond double (1e400).
    throw InputError(source, std::string("invalid JSON: ") + e.what());
  }
}

inline const nlohmann::json& Require(const nlohmann::json& object, const char* field,
                                     const Where& where) {
  if (!object.is_object()) throw InputError(where.file, where.record, field, "record is not an object");
  const auto it = object.find(field);
  if (it == object.end()) throw InputError(where.file, where.record, field, "missing");
  return *it;
}

inline double RequireNumber(const nlohmann::json& object, const char* field, const Where& where) {
  const nlohmann::json& value = Require(object, field, where);
  if (!value.is_number()) throw InputError(where.file, where.record, field, "expected a number");
  const double number = value.get<double>();
  if (!std::isfinite(number)) throw InputError(where.file, where.record, field, "not a finite number");
  return number;
}

inline std::string RequireString(const nlohmann::json& object, const char* field,
                                 const Where& where) {
  const nlohmann::json& value = Require(object, field, where);
  if (!value.is_string()) throw InputError(where.file, where.record, field, "expected a string");
  return value.get<std::string>();
}

inline std::vector<double> RequireNumbers(const nlohmann::json& object, const char* field,
                                          std::size_t count, const Where& where) {
  const nlohmann::json& value = Require(object, field, where);
  bool ok = value.is_array() && value.size() == count;
  if (ok)
    for (const nlohmann::json& v : value) ok = ok && v.is_number() && std::isfinite(v.get<double>());
  if (!ok)
    throw InputError(where.file, where.record, field,
                     "expected " + std::to_string(count) + " numbers");
  return value.get<std::vector<double>>();
}

}  // namespace bev::dataset::argoverse::internal
