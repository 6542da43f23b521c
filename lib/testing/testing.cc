#include "testing/testing.h"

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <mutex>
#include <system_error>
#include <vector>

namespace bev::testing {
namespace {

// Every directory MakeTempDir made, removed when the test process exits, so a
// test run leaves nothing behind in /tmp. BEV_KEEP_TEST_DIRS=1 keeps them for
// a post-mortem.
class TempDirRegistry {
 public:
  void Add(const std::filesystem::path& dir) {
    const std::lock_guard<std::mutex> lock(mutex_);
    dirs_.push_back(dir);
  }

  ~TempDirRegistry() {
    const char* keep = std::getenv("BEV_KEEP_TEST_DIRS");
    if (keep != nullptr && *keep != '\0' && *keep != '0') return;
    for (const std::filesystem::path& dir : dirs_) {
      std::error_code ignored;  // a test may have removed it, or made it unremovable
      std::filesystem::remove_all(dir, ignored);
    }
  }

 private:
  std::mutex mutex_;
  std::vector<std::filesystem::path> dirs_;
};

TempDirRegistry& Registry() {
  static TempDirRegistry registry;
  return registry;
}

}  // namespace

std::optional<std::filesystem::path> FixturePath(const std::string& relative) {
  const char* env = std::getenv("BEV_FIXTURES_DIR");
  if (env == nullptr || *env == '\0') return std::nullopt;
  const std::filesystem::path path = std::filesystem::path(env) / relative;
  if (!std::filesystem::exists(path)) return std::nullopt;
  return path;
}

std::filesystem::path MakeTempDir(const std::string& prefix) {
  static std::atomic<int> counter{0};
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("bevforge-" + prefix + "-" + std::to_string(::getpid()) + "-" +
       std::to_string(counter.fetch_add(1)));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Registry().Add(dir);
  return dir;
}

std::vector<std::array<float, 3>> PcdBinXyz(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> bytes(std::istreambuf_iterator<char>(in), {});
  std::vector<std::array<float, 3>> points;
  for (std::size_t i = 0; i + 20 <= bytes.size(); i += 20) {
    std::array<float, 3>& xyz = points.emplace_back();
    std::memcpy(xyz.data(), bytes.data() + i, sizeof xyz);
  }
  return points;
}

}  // namespace bev::testing
