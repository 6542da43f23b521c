#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace bev::records {

// WebDataset-style tar shards: a sample is a run of consecutive members that
// share a key (no dots): "<key>.<suffix>", e.g. "<key>.labels.png".
struct ShardMember {
  std::string suffix;  // "labels.png", "json", "jpg"
  std::vector<std::uint8_t> bytes;
};

struct ShardSample {
  std::string key;
  std::vector<ShardMember> members;
};

// One shard as the wids index lists it. `url` is relative to the index file.
struct ShardEntry {
  std::string url;
  std::size_t nsamples = 0;
  std::uint64_t filesize = 0;
  std::string md5sum;  // lowercase hex
  friend bool operator==(const ShardEntry&, const ShardEntry&) = default;
};

// When a shard closes: at `max_samples` samples, or before a sample that
// would take the file past `max_bytes` (a lone sample bigger than that still
// gets a shard of its own).
struct ShardLimits {
  std::size_t max_samples = 1000;
  std::uint64_t max_bytes = 1'000'000'000;
};

// Exact bytes a sample with these member sizes takes in our tars: a 512-byte
// ustar header per member, data padded to 512 bytes. Member names must fit the
// 100-character ustar name field (WriteTarShard checks).
std::uint64_t TarSampleBytes(std::span<const std::uint64_t> member_sizes);
// The end-of-archive marker (two zero blocks); our tars have no further padding.
inline constexpr std::uint64_t kTarEndBytes = 1024;

// Splits samples of the given tar sizes (TarSampleBytes) into shards under
// `limits`; returns each shard's first sample index, in order.
std::vector<std::size_t> PlanShards(std::span<const std::uint64_t> sample_bytes,
                                    const ShardLimits& limits);

// Writes samples 0..count-1 (sample_at(i), asked for in order, one at a time so
// a shard never has to fit in memory) as one tar at `path`: temp name, fsync,
// rename, so `path` is never half written. Deterministic bytes: ustar, mtime 0,
// uid/gid 0, mode 0644, empty user/group names, no trailing block padding.
// Throws std::invalid_argument for a key with a dot or a name over 100 bytes.
ShardEntry WriteTarShard(const std::filesystem::path& path, std::size_t count,
                         const std::function<ShardSample(std::size_t)>& sample_at);

// The regular-file members of a tar, in archive order. Throws InputError
// naming the file when it is not a readable tar.
struct TarMember {
  std::string name;
  std::vector<std::uint8_t> bytes;
};
std::vector<TarMember> ReadTar(const std::filesystem::path& path);

// Groups members into samples by key (the name up to the first dot), in order.
// Throws InputError naming the file and member when a key repeats apart from
// its run (a broken sample grouping).
std::vector<ShardSample> GroupTarSamples(const std::filesystem::path& path,
                                         std::vector<TarMember> members);

// MD5 of a file's bytes, streamed.
std::string FileMd5(const std::filesystem::path& path);

// The wids shard index: {"__kind__": "wids-shard-index-v1", "wids_version": 1,
// "name": name, "shardlist": [{"url", "nsamples", "filesize", "md5sum"}]}.
std::string ShardIndexJson(const std::string& name, std::span<const ShardEntry> shards);
// Reads one back; InputError names the file and the shardlist record.
std::vector<ShardEntry> ReadShardIndex(const std::filesystem::path& path);

}  // namespace bev::records
