#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace bev {

// Reads a whole file; throws InputError naming the file when it cannot, or
// when it is not a regular file (a directory, a FIFO, a device: refused
// before reading, so a FIFO cannot block the run).
std::vector<std::uint8_t> ReadFileBytes(const std::filesystem::path& path);
std::string ReadFileText(const std::filesystem::path& path);
// Reads a whole file into `buffer`, reusing its capacity: for hot loops that
// read one file per item, where a fresh buffer costs a zero-fill and page
// faults per call.
void ReadFileInto(const std::filesystem::path& path, std::vector<std::uint8_t>* buffer);

// A regular file (OpenRegularFile's checks) read front to back in pieces the
// caller sizes: a reader that converts records can do so while a piece is
// still in cache, instead of reading the whole file and then walking it again
// from memory. Throws InputError naming the file.
class SequentialFile {
 public:
  explicit SequentialFile(const std::filesystem::path& path);
  SequentialFile(const SequentialFile&) = delete;
  SequentialFile& operator=(const SequentialFile&) = delete;
  ~SequentialFile();
  // In bytes, when opened.
  std::size_t size() const { return size_; }
  // Fills `out` with the next out.size() bytes ("file shrank while being
  // read" when the file ends first).
  void Read(std::span<std::uint8_t> out);

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  std::size_t size_ = 0;
};

// Throws InputError unless `path` is a regular file (symlinks followed).
void RequireRegularFile(const std::filesystem::path& path);

// Opens `path` read-only without blocking on a FIFO, and refuses anything but
// a regular file (InputError naming it). Returns the descriptor, which the
// caller closes, and sets *size_bytes.
int OpenRegularFile(const std::filesystem::path& path, std::size_t* size_bytes);

// Whether `relative` (a path read from a dataset file), joined to `root`,
// still names something inside `root` once '..' and symlinks are resolved
// (weakly_canonical of both, then a component-wise prefix test). An absolute
// `relative` is never inside.
bool ResolvesInside(const std::filesystem::path& root, const std::filesystem::path& relative);

// The cheap, lexical half of ResolvesInside (no system call): relative, no
// '..' component, no NUL. For paths checked again where they are read.
bool LexicallyInside(std::string_view relative);

// A name fit to be one path component inside a known directory: non-empty,
// not "." or "..", and without '/' or NUL.
bool IsPlainFileName(std::string_view name);

// Whether WriteFileAtomic waits for the data to reach the disk before the
// file appears at its name (the link or the rename).
enum class Durability {
  kSynced,  // fdatasync first: the final name survives a power loss with full content
  // No fdatasync: still never partial after kill -9 (the page cache outlives the
  // process), but a power loss may leave the final name empty. For files a
  // resumed run verifies by decoding anyway (label PNGs), where the sync would
  // cost more than the label.
  kProcessCrashSafe,
};

// Writes `bytes` to `path` so that `path` is either absent, its old content, or
// the complete new content, even after kill -9. Where the filesystem has
// unnamed files (O_TMPFILE: ext4, xfs, btrfs, tmpfs) the bytes go to one in
// the same directory, which is then linked at `path` (or, when `path` exists,
// at a unique temp name renamed over it); a crash before the link leaves
// nothing. Elsewhere they go to a unique temp name, then are renamed over
// `path`. A temp name is created with O_EXCL | O_NOFOLLOW (or a link, which
// never follows one) under an unpredictable name, so a file or symlink
// planted there is never written through.
// Parent directories are created. Throws std::runtime_error on I/O failure.
void WriteFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                     Durability durability = Durability::kSynced);
void WriteFileAtomic(const std::filesystem::path& path, std::string_view text,
                     Durability durability = Durability::kSynced);

// The temp name WriteFileAtomic uses; stale ones are recognisable and safe to delete.
bool IsAtomicTempName(const std::filesystem::path& path);
// A fresh temp name for `path` (same directory, IsAtomicTempName), and a
// descriptor opened O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW on it; for
// writers that stream a file before renaming it. Throws std::runtime_error.
int CreateTempFileFor(const std::filesystem::path& path, std::filesystem::path* temp);

}  // namespace bev
