#pragma once

// Private to the records readers: an integer field read without nlohmann's
// get<T>(), which converts a float (1e300) or an out-of-range integer with a
// plain cast: undefined behaviour or silent wraparound.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>
#include <optional>
#include <type_traits>

namespace bev::records::internal {

// `value` as a T when it is a JSON integer within T's range, else nullopt.
template <typename T>
std::optional<T> JsonInteger(const nlohmann::json& value) {
  static_assert(std::is_integral_v<T> && !std::is_same_v<T, bool>);
  if (value.is_number_unsigned()) {
    const std::uint64_t v = value.get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<T>::max())) return std::nullopt;
    return static_cast<T>(v);
  }
  if (value.is_number_integer()) {  // negative: nlohmann keeps non-negatives unsigned
    const std::int64_t v = value.get<std::int64_t>();
    if constexpr (std::is_unsigned_v<T>) {
      return std::nullopt;
    } else {
      if (v < std::numeric_limits<T>::min() || v > std::numeric_limits<T>::max()) return std::nullopt;
      return static_cast<T>(v);
    }
  }
  return std::nullopt;
}

}  // namespace bev::records::internal
