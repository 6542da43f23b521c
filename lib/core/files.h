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

// Writes `bytes` to `path` so that `path` is either absent, its old content, or
// the complete new content, even after kill -9: the bytes go to a unique temp
// name in the same directory, are fsync'ed, then renamed over `path`.
// Parent directories are created. Throws std::runtime_error on I/O failure.
void WriteFileAtomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes);
void WriteFileAtomic(const std::filesystem::path& path, std::string_view text);

// The temp name WriteFileAtomic uses; stale ones are recognisable and safe to delete.
bool IsAtomicTempName(const std::filesystem::path& path);

}  // namespace bev
