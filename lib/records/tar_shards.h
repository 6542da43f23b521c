#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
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

// The shard rule, one sample at a time: a shard closes at limits.max_samples
// samples, or before a sample that would take the file past limits.max_bytes.
class ShardCutter {
 public:
  explicit ShardCutter(const ShardLimits& limits) : limits_(limits) {}
  // Whether the next sample, of this many tar bytes (TarSampleBytes), starts a
  // new shard; it is then counted into the current one.
  bool StartsShard(std::uint64_t sample_bytes);

 private:
  ShardLimits limits_;
  std::size_t in_shard_ = 0;
  std::uint64_t shard_bytes_ = kTarEndBytes;
};

// Writes one tar sample by sample, so a shard never has to fit in memory: to a
// temp name; Close() fsyncs and renames it to `path`, so `path` is never half
// written; destroyed unclosed, the temp file is removed. Deterministic bytes:
// ustar, mtime 0, uid/gid 0, mode 0644, empty user/group names, no trailing
// block padding, so the size is TarSampleBytes of the samples + kTarEndBytes.
// Add throws std::invalid_argument for a key with a dot or a name over 100
// bytes; I/O failures throw std::runtime_error naming the file.
class TarShardWriter {
 public:
  explicit TarShardWriter(std::filesystem::path path);
  ~TarShardWriter();
  TarShardWriter(const TarShardWriter&) = delete;
  TarShardWriter& operator=(const TarShardWriter&) = delete;

  void Add(const ShardSample& sample);
  std::size_t samples() const { return samples_; }
  ShardEntry Close();

 private:
  struct State;  // libarchive's handles, kept out of this header
  void Abandon();
  std::filesystem::path path_;
  std::filesystem::path temp_;
  std::unique_ptr<State> state_;
  std::size_t samples_ = 0;
};

// Writes samples 0..count-1 (sample_at(i), asked for in order) with a
// TarShardWriter.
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
