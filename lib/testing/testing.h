#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace bev::testing {

// ../shared/fixtures (or $BEV_FIXTURES_DIR) when it holds `relative`, else nullopt.
// Tests call GTEST_SKIP() on nullopt so a checkout without the real data passes.
std::optional<std::filesystem::path> FixturePath(const std::string& relative);

// A fresh, empty directory under the system temp dir, unique per call; removed
// when the test process exits (kept if BEV_KEEP_TEST_DIRS=1).
std::filesystem::path MakeTempDir(const std::string& prefix);

// The x, y, z of each return of a nuScenes LiDAR sweep file (.pcd.bin: five
// float32 a return, x, y, z, intensity, ring): the fixtures' real sweep for
// the tests and benchmarks of modules below the dataset readers.
std::vector<std::array<float, 3>> PcdBinXyz(const std::filesystem::path& path);

}  // namespace bev::testing

#define BEV_REQUIRE_FIXTURE(var, relative)                                          \
  const auto var##_opt = ::bev::testing::FixturePath(relative);                    \
  if (!var##_opt) GTEST_SKIP() << "fixture " << (relative) << " absent; skipping"; \
  const std::filesystem::path var = *var##_opt
