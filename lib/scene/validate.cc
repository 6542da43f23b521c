#include "scene/validate.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/input_error.h"

namespace bev::scene {
namespace {

std::atomic<std::size_t> g_quaternion_warnings{0};
constexpr std::size_t kWarningsPrinted = 5;

std::string Number(double value) {
  std::ostringstream text;
  text.precision(17);
  text << value;
  return text.str();
}

}  // namespace

std::array<double, 4> ValidatedQuaternion(const std::array<double, 4>& q,
                                          const ValueSource& source, const char* field) {
  for (double v : q)
    if (!std::isfinite(v)) throw InputError(source.file, source.record, field, "not a finite number");
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (norm == 0) throw InputError(source.file, source.record, field, "zero quaternion");
  const double deviation = std::abs(norm - 1);
  if (deviation > kQuaternionMaxDeviation)
    throw InputError(source.file, source.record, field,
                     "quaternion norm " + Number(norm) + " is not 1 (more than " +
                         Number(kQuaternionMaxDeviation) + " off)");
  if (deviation > kQuaternionSilentDeviation &&
      g_quaternion_warnings.fetch_add(1) < kWarningsPrinted) {
    const InputError note(source.file, source.record, field,
                          "quaternion norm " + Number(norm) + ", normalised");
    std::fprintf(stderr, "bevforge: warning: %s\n", note.what());
  }
  return {q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm};
}

void ValidateTranslation(const double* xyz, std::size_t count, const ValueSource& source,
                         const char* field) {
  for (std::size_t i = 0; i < count; ++i) {
    ValidateFinite(xyz[i], source, field);
    if (std::abs(xyz[i]) > kMaxTranslationM)
      throw InputError(source.file, source.record, field,
                       Number(xyz[i]) + " m is beyond ±" + Number(kMaxTranslationM) + " m");
  }
}

void ValidateBoxSize(double metres, const ValueSource& source, const char* field) {
  ValidateFinite(metres, source, field);
  if (!(metres > 0) || metres > kMaxBoxSizeM)
    throw InputError(source.file, source.record, field,
                     Number(metres) + " m: a box size must be > 0 and at most " +
                         Number(kMaxBoxSizeM) + " m");
}

void ValidateFocalLength(double pixels, const ValueSource& source, const char* field) {
  ValidateFinite(pixels, source, field);
  if (!(pixels > 0)) throw InputError(source.file, source.record, field, "focal length must be > 0");
}

void ValidateFinite(double value, const ValueSource& source, const char* field) {
  if (!std::isfinite(value)) throw InputError(source.file, source.record, field, "not a finite number");
}

void RequireSweepPoints(std::size_t count, const std::filesystem::path& file) {
  if (count == 0) throw InputError(file, "empty LiDAR sweep (0 points)");
}

std::size_t QuaternionWarnings() { return g_quaternion_warnings.load(); }

}  // namespace bev::scene
