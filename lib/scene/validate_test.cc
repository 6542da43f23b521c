#include "scene/validate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "core/input_error.h"

namespace bev::scene {
namespace {

const std::filesystem::path kFile = "/d/ego_pose.json";

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ValidateTest, QuaternionIsNormalisedWithinTheTolerance) {
  const std::array<double, 4> q = ValidatedQuaternion({0, 0, 0, 1.001}, {kFile, "3"}, "rotation");
  EXPECT_DOUBLE_EQ(q[3], 1.0);
  const std::array<double, 4> half = ValidatedQuaternion({0.5, 0.5, 0.5, 0.5}, {kFile, "3"}, "rotation");
  EXPECT_DOUBLE_EQ(half[0], 0.5);
}

TEST(ValidateTest, ZeroFarOffOrNonFiniteQuaternionsAreRefused) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const std::array<double, 4> q : {std::array<double, 4>{0, 0, 0, 0}, {1.02, 0, 0, 0},
                                        {0.5, 0, 0, 0}, {nan, 0, 0, 1}, {INFINITY, 0, 0, 0}}) {
    const std::string message = ErrorOf([&] { ValidatedQuaternion(q, {kFile, "3"}, "rotation"); });
    EXPECT_NE(message.find("/d/ego_pose.json: record 3: field 'rotation'"), std::string::npos)
        << q[0] << ": " << message;
  }
}

TEST(ValidateTest, SizesTranslationsAndFocalLengths) {
  const double ok[3] = {1e6, -1e6, 0};
  EXPECT_EQ(ErrorOf([&] { ValidateTranslation(ok, 3, {kFile, "1"}, "translation"); }), "");
  const double far[3] = {0, 1e308, 0};
  EXPECT_NE(ErrorOf([&] { ValidateTranslation(far, 3, {kFile, "1"}, "translation"); }), "");
  EXPECT_EQ(ErrorOf([] { ValidateBoxSize(0.3, {kFile, "1"}, "size"); }), "");
  for (double bad : {0.0, -1.0, 1001.0, 1e308, std::nan("")})
    EXPECT_NE(ErrorOf([&] { ValidateBoxSize(bad, {kFile, "1"}, "size"); }).find("field 'size'"),
              std::string::npos)
        << bad;
  EXPECT_EQ(ErrorOf([] { ValidateFocalLength(1266.4, {kFile, "1"}, "fx"); }), "");
  for (double bad : {0.0, -5.0, std::nan("")})
    EXPECT_NE(ErrorOf([&] { ValidateFocalLength(bad, {kFile, "1"}, "fx"); }), "") << bad;
  EXPECT_NE(ErrorOf([] { RequireSweepPoints(0, "/d/a.pcd.bin"); }).find("a.pcd.bin"),
            std::string::npos);
  EXPECT_EQ(ErrorOf([] { RequireSweepPoints(1, "/d/a.pcd.bin"); }), "");
}

}  // namespace
}  // namespace bev::scene
