#include "testing/testing.h"

#include <unistd.h>

#include <atomic>
#include <cstdlib>

namespace bev::testing {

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
  return dir;
}

}  // namespace bev::testing
