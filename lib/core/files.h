#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace bev {

// Reads a whole file; throws InputError naming the file when it cannot.
std::vector<std::uint8_t> ReadFileBytes(const std::filesystem::path& path);
std::string ReadFileText(const std::filesystem::path& path);
// Reads a whole file into `buffer`, reusing its capacity: for hot loops that
// read one file per item, where a fresh buffer costs a zero-fill and page
// faults per call.
void ReadFileInto(const std::filesystem::path& path, std::vector<std::uint8_t>* buffer);

// Whether WriteFileAtomic waits for the data to reach the disk before the rename.
enum class Durability {
  kSynced,  // fdatasync first: the final name survives a power loss with full content
  // No fdatasync: still never partial after kill -9 (the page cache outlives the
  // process), but a power loss may leave the final name empty. For files a
  // resumed run verifies by decoding anyway (label PNGs), where the sync would
  // cost more than the label.
  kProcessCrashSafe,
};

// Writes `bytes` to `path` so that `path` is either absent, its old content, or
// the complete new content, even after kill -9: the bytes go to a unique temp
// name in the same directory, then are renamed over `path`.
// Parent directories are created. Throws std::runtime_error on I/O failure.
void WriteFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes,
                     Durability durability = Durability::kSynced);
void WriteFileAtomic(const std::filesystem::path& path, std::string_view text,
                     Durability durability = Durability::kSynced);

// The temp name WriteFileAtomic uses; stale ones are recognisable and safe to delete.
bool IsAtomicTempName(const std::filesystem::path& path);

}  // namespace bev
