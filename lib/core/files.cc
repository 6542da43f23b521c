#include "core/files.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>

#include "core/input_error.h"

namespace bev {
namespace {

constexpr std::string_view kTempMarker = ".bevtmp.";

std::runtime_error IoError(const std::filesystem::path& path, const char* what) {
  return std::runtime_error(path.string() + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

void ReadFileInto(const std::filesystem::path& path, std::vector<std::uint8_t>* buffer) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path, "cannot open file");
  const std::streamsize size = in.tellg();
  buffer->resize(static_cast<std::size_t>(size));
  in.seekg(0);
  if (size > 0 && !in.read(reinterpret_cast<char*>(buffer->data()), size))
    throw InputError(path, "read failed");
}

std::vector<std::uint8_t> ReadFileBytes(const std::filesystem::path& path) {
  std::vector<std::uint8_t> bytes;
  ReadFileInto(path, &bytes);
  return bytes;
}

std::string ReadFileText(const std::filesystem::path& path) {
  const std::vector<std::uint8_t> bytes = ReadFileBytes(path);
  return std::string(bytes.begin(), bytes.end());
}

void WriteFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                     Durability durability) {
  static std::atomic<std::uint64_t> counter{0};
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  const std::filesystem::path temp =
      path.string() + std::string(kTempMarker) + std::to_string(::getpid()) + "." +
      std::to_string(counter.fetch_add(1));
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(temp, "cannot create");
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      ::unlink(temp.c_str());
      throw IoError(temp, "write failed");
    }
    written += static_cast<std::size_t>(n);
  }
  // fdatasync before rename: otherwise a crash can leave the final name
  // pointing at an empty file on some filesystems.
  const bool synced = durability == Durability::kProcessCrashSafe || ::fdatasync(fd) == 0;
  if (!synced || ::close(fd) != 0) {
    ::unlink(temp.c_str());
    throw IoError(temp, "sync failed");
  }
  if (::rename(temp.c_str(), path.c_str()) != 0) {
    ::unlink(temp.c_str());
    throw IoError(path, "rename failed");
  }
}

void WriteFileAtomic(const std::filesystem::path& path, std::string_view text,
                     Durability durability) {
  WriteFileAtomic(path,
                  std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()),
                                                text.size()),
                  durability);
}

bool IsAtomicTempName(const std::filesystem::path& path) {
  return path.filename().string().find(kTempMarker) != std::string::npos;
}

}  // namespace bev
