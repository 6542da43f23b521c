#include "core/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>
#include <stdexcept>

#include "core/input_error.h"

namespace bev {
namespace {

constexpr std::string_view kTempMarker = ".bevtmp.";

std::runtime_error IoError(const std::filesystem::path& path, const char* what) {
  return std::runtime_error(path.string() + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

void RequireRegularFile(const std::filesystem::path& path) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0)
    throw InputError(path, std::string("cannot open file: ") + std::strerror(errno));
  if (!S_ISREG(info.st_mode))
    throw InputError(path, "not a regular file (a directory, FIFO or device)");
}

int OpenRegularFile(const std::filesystem::path& path, std::size_t* size_bytes) {
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer;
  // fstat on the open descriptor then refuses anything but a regular file.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw InputError(path, std::string("cannot open file: ") + std::strerror(errno));
  struct stat info {};
  if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
    ::close(fd);
    throw InputError(path, "not a regular file (a directory, FIFO or device)");
  }
  *size_bytes = static_cast<std::size_t>(info.st_size);
  return fd;
}

SequentialFile::SequentialFile(const std::filesystem::path& path) : path_(path) {
  fd_ = OpenRegularFile(path, &size_);  // here: size_'s initializer runs after fd_'s
}

SequentialFile::~SequentialFile() { ::close(fd_); }

void SequentialFile::Read(std::span<std::uint8_t> out) {
  std::size_t done = 0;
  while (done < out.size()) {
    const ssize_t n = ::read(fd_, out.data() + done, out.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw InputError(path_, n == 0 ? "file shrank while being read" : "read failed");
    done += static_cast<std::size_t>(n);
  }
}

void ReadFileInto(const std::filesystem::path& path, std::vector<std::uint8_t>* buffer) {
  SequentialFile file(path);
  buffer->resize(file.size());
  file.Read(*buffer);
}

namespace {

// The exact rule: both sides through weakly_canonical, then a component-wise
// prefix test. About 40 µs a call, so only for paths with '..' or a symlink.
bool CanonicallyInside(const std::filesystem::path& root, const std::filesystem::path& relative) {
  std::error_code error;
  // The root is the same for every path of a run: resolve it once per thread.
  thread_local std::filesystem::path cached_root, cached_base;
  if (root != cached_root || cached_base.empty()) {
    cached_base = std::filesystem::weakly_canonical(root, error);
    if (error) return false;
    cached_root = root;
  }
  const std::filesystem::path& base = cached_base;
  const std::filesystem::path target = std::filesystem::weakly_canonical(base / relative, error);
  if (error) return false;
  auto b = base.begin();
  auto t = target.begin();
  for (; b != base.end(); ++b, ++t)
    if (t == target.end() || *b != *t) return false;
  return true;
}

}  // namespace

bool ResolvesInside(const std::filesystem::path& root, const std::filesystem::path& relative) {
  if (relative.empty() || relative.is_absolute()) return false;
  // Fast path, a few lstat calls: no '.' or '..' and no symlink among the
  // components that exist means the path lies physically under root.
  for (const std::filesystem::path& part : relative)
    if (part == ".." || part == ".") return CanonicallyInside(root, relative);
  std::filesystem::path current = root;
  for (const std::filesystem::path& part : relative) {
    current /= part;
    struct stat info {};
    if (::lstat(current.c_str(), &info) != 0) return true;  // the rest does not exist yet
    if (S_ISLNK(info.st_mode)) return CanonicallyInside(root, relative);
  }
  return true;
}

bool LexicallyInside(std::string_view relative) {
  if (relative.empty() || relative.front() == '/' || relative.find('\0') != std::string_view::npos)
    return false;
  for (std::size_t begin = 0; begin <= relative.size();) {
    std::size_t end = relative.find('/', begin);
    if (end == std::string_view::npos) end = relative.size();
    if (relative.substr(begin, end - begin) == "..") return false;
    begin = end + 1;
  }
  return true;
}

bool IsPlainFileName(std::string_view name) {
  return !name.empty() && name != "." && name != ".." &&
         name.find_first_of(std::string_view("/\0", 2)) == std::string_view::npos;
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

namespace {

// A temp name for `path`: unpredictable per process, so nobody can plant a
// file at the next one; the create (O_EXCL | O_NOFOLLOW, or a link) refuses
// one that is there anyway, and we then try another.
std::filesystem::path NextTempName(const std::filesystem::path& path) {
  static std::atomic<std::uint64_t> counter{0};
  static const std::uint64_t salt = [] {
    std::random_device device;
    return (std::uint64_t{device()} << 32) ^ device();
  }();
  static const std::string pid = std::to_string(::getpid());
  return path.string() + std::string(kTempMarker) + pid + "." +
         std::to_string(salt ^ (counter.fetch_add(1) * 0x9E3779B97F4A7C15ull));
}

// CreateTempFileFor's open: the descriptor, or -1 with errno set.
int OpenTempFile(const std::filesystem::path& path, std::filesystem::path* temp) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    *temp = NextTempName(path);
    const int fd =
        ::open(temp->c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd >= 0 || (errno != EEXIST && errno != ELOOP)) return fd;
  }
  errno = EEXIST;
  return -1;
}

// Throws IoError(named, what) for the error errno holds, after closing fd
// (when >= 0) and removing `temp` (when not empty): neither may change the
// error reported.
[[noreturn]] void FailWriting(int fd, const std::filesystem::path& temp,
                              const std::filesystem::path& named, const char* what) {
  const int error = errno;
  if (fd >= 0) ::close(fd);
  if (!temp.empty()) ::unlink(temp.c_str());
  errno = error;
  throw IoError(named, what);
}

// All of bytes to fd; false with errno set on a failure.
bool WriteAll(int fd, std::span<const std::uint8_t> bytes) {
  std::size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    written += static_cast<std::size_t>(n);
  }
  return true;
}

// WriteFileAtomic through an unnamed file (O_TMPFILE) in path's directory,
// linked at `path` once written (through /proc/self/fd, which needs no
// privilege): two system calls fewer than a temp name and a rename, and a
// crash leaves no temp file behind. An existing file at `path` is replaced
// through a temp name and a rename, as before. False, with nothing left behind,
// when this way is closed (no such directory, a filesystem or kernel without
// unnamed files, no /proc; what was written is dropped with the unnamed
// file): the caller then takes the temp-name way.
bool WriteThroughUnnamedFile(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                             Durability durability) {
#if defined(O_TMPFILE)
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const int fd = ::open(dir.c_str(), O_TMPFILE | O_WRONLY | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  if (!WriteAll(fd, bytes)) FailWriting(fd, {}, path, "write failed");
  if (durability == Durability::kSynced && ::fdatasync(fd) != 0) FailWriting(fd, {}, path, "sync failed");
  char self[32];
  std::snprintf(self, sizeof self, "/proc/self/fd/%d", fd);
  bool published = ::linkat(AT_FDCWD, self, AT_FDCWD, path.c_str(), AT_SYMLINK_FOLLOW) == 0;
  for (int attempt = 0; !published && errno == EEXIST && attempt < 100; ++attempt) {
    // `path` exists: linked at a fresh temp name, then renamed over it.
    const std::filesystem::path temp = NextTempName(path);
    if (::linkat(AT_FDCWD, self, AT_FDCWD, temp.c_str(), AT_SYMLINK_FOLLOW) != 0) continue;
    if (::rename(temp.c_str(), path.c_str()) != 0) FailWriting(fd, temp, path, "rename failed");
    published = true;
  }
  const int link_error = errno;
  if (::close(fd) != 0 && published) throw IoError(path, "close failed");
  errno = link_error;
  return published;
#else
  (void)path, (void)bytes, (void)durability;
  return false;
#endif
}

[[noreturn]] void ThrowTempFileError(const std::filesystem::path& temp) {
  if (errno == EEXIST) throw IoError(temp, "cannot create (every temp name taken)");
  throw IoError(temp, "cannot create");
}

}  // namespace

int CreateTempFileFor(const std::filesystem::path& path, std::filesystem::path* temp) {
  const int fd = OpenTempFile(path, temp);
  if (fd < 0) ThrowTempFileError(*temp);
  return fd;
}

void WriteFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                     Durability durability) {
  if (WriteThroughUnnamedFile(path, bytes, durability)) return;
  std::filesystem::path temp;
  // Most writes go to a directory that exists: it is created only when the
  // temp file cannot be (a stat per file cost more than the file's write).
  int fd = OpenTempFile(path, &temp);
  if (fd < 0 && errno == ENOENT && path.has_parent_path()) {
    std::filesystem::create_directories(path.parent_path());
    fd = OpenTempFile(path, &temp);
  }
  if (fd < 0) ThrowTempFileError(temp);
  if (!WriteAll(fd, bytes)) FailWriting(fd, temp, temp, "write failed");
  // fdatasync before rename: otherwise a crash can leave the final name
  // pointing at an empty file on some filesystems.
  if (durability == Durability::kSynced && ::fdatasync(fd) != 0) FailWriting(fd, temp, temp, "sync failed");
  if (::close(fd) != 0) FailWriting(-1, temp, temp, "sync failed");
  if (::rename(temp.c_str(), path.c_str()) != 0) FailWriting(-1, temp, path, "rename failed");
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
