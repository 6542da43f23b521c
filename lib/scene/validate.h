#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <string>

// The one rule both dataset readers apply to the numbers they read, so the
// same bad value is refused (InputError naming file, record and field) by
// either, instead of becoming a wrong label.
namespace bev::scene {

// Where a value came from, for the error message.
struct ValueSource {
  const std::filesystem::path& file;
  std::string record;
};

// Beyond these a value is not a measurement but a corrupt file: 1e7 m is
// ten times the size of any city frame either dataset uses, 1 km is a box
// no road vehicle comes near.
inline constexpr double kMaxTranslationM = 1e7;
inline constexpr double kMaxBoxSizeM = 1000;
// A quaternion's norm may differ from 1 by rounding in the file (normalised,
// silently, up to kQuaternionSilentDeviation; with a warning up to
// kQuaternionMaxDeviation); further off, or zero, it is refused.
inline constexpr double kQuaternionSilentDeviation = 1e-6;
inline constexpr double kQuaternionMaxDeviation = 1e-2;

// A rotation stored [w, x, y, z]: finite, |q| within kQuaternionMaxDeviation
// of 1. Returns it normalised (the readers keep their own normalisation at
// use, MakeRigid3 / Eigen, so their labels keep the bytes they had).
std::array<double, 4> ValidatedQuaternion(const std::array<double, 4>& wxyz,
                                          const ValueSource& source, const char* field);
// A translation or position: finite, every coordinate within ±kMaxTranslationM.
void ValidateTranslation(const double* xyz, std::size_t count, const ValueSource& source,
                         const char* field);
// One box extent: finite, > 0 and at most kMaxBoxSizeM.
void ValidateBoxSize(double metres, const ValueSource& source, const char* field);
// A focal length or principal point: finite (and, for a focal length, > 0).
void ValidateFocalLength(double pixels, const ValueSource& source, const char* field);
void ValidateFinite(double value, const ValueSource& source, const char* field);

// A LiDAR sweep must hold at least one point: an empty one is a bad input of
// its item (exit 2, or a failures.json entry with --keep-going), not a label
// that is all INVALID.
void RequireSweepPoints(std::size_t count, const std::filesystem::path& file);

// How many quaternions were normalised with a warning so far (the first few
// are printed to stderr; the rest only counted).
std::size_t QuaternionWarnings();

}  // namespace bev::scene
