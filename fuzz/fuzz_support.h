#pragma once

// Shared by the libFuzzer targets (fuzz/README.md). A target hands its input to
// a parser inside ExpectOnlyInputErrors: bev::InputError is the documented
// rejection of bad bytes; anything else that escapes (another exception type)
// is reported and aborts, so libFuzzer records the input as a crash. Aborts,
// sanitizer reports, timeouts and OOMs are caught by libFuzzer itself.

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <string_view>
#include <typeinfo>

#include "core/input_error.h"

namespace bev::fuzz {

// Runs `parse`; returns true when it accepted the input, false when it threw
// InputError. Any other exception is a finding.
template <typename F>
bool ExpectOnlyInputErrors(F&& parse) {
  try {
    parse();
    return true;
  } catch (const InputError&) {
    return false;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "FINDING: %s escaped the parser: %s\n", typeid(e).name(), e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "FINDING: a non-std exception escaped the parser\n");
    std::abort();
  }
}

// A per-process scratch directory on a RAM file system when there is one
// (/dev/shm), for parsers that take a path. Removed at exit; a crashed run
// leaves it behind, named by its pid, and the next run removes those of
// processes that are gone.
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    std::error_code error;
    const std::filesystem::path base =
        std::filesystem::is_directory("/dev/shm", error) ? std::filesystem::path("/dev/shm")
                                                         : std::filesystem::temp_directory_path();
    constexpr std::string_view kPrefix = "bevforge-fuzz-";
    for (const auto& entry : std::filesystem::directory_iterator(base, error)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind(kPrefix, 0) != 0) continue;
      const long pid = std::strtol(name.c_str() + kPrefix.size(), nullptr, 10);
      if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)
        std::filesystem::remove_all(entry.path(), error);
    }
    std::filesystem::path made = base / (std::string(kPrefix) + std::to_string(::getpid()));
    std::filesystem::remove_all(made, error);
    std::filesystem::create_directories(made);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(ScratchDir(), ignored);
    });
    return made;
  }();
  return dir;
}

// Writes `bytes` to `path` (truncating): the fuzz input as a file.
inline void WriteBytes(const std::filesystem::path& path, std::span<const std::uint8_t> bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out) {
    std::fprintf(stderr, "fuzz harness: cannot write %s\n", path.c_str());
    std::abort();
  }
}

// Writes the input to <scratch>/<name> and returns the path.
inline std::filesystem::path InputAsFile(const std::uint8_t* data, std::size_t size,
                                         const std::string& name) {
  const std::filesystem::path path = ScratchDir() / name;
  WriteBytes(path, {data, size});
  return path;
}

// BEV_FUZZ_TRACE=1: a target prints its verdicts per input (to see which
// paths a seed reaches: `BEV_FUZZ_TRACE=1 build-asan/fuzz/fuzz_<target> FILE`).
inline bool Tracing() {
  static const bool on = std::getenv("BEV_FUZZ_TRACE") != nullptr;
  return on;
}

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace bev::fuzz
