#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "records/tar_shards.h"

namespace bev::records {

// <out>/shards/manifest.json: every sample key with its shard, plus what a
// merge needs to prove that partial runs add up to the whole selection
// (schemas/shard-manifest.schema.json). Dataset-neutral: a "group" is a
// scene (nuScenes) or a log (Argoverse), the unit partitions are made of.
struct ManifestSample {
  std::string key;
  std::size_t shard = 0;        // into `shards`
  std::size_t group_index = 0;  // into the whole run's group list (work order)
};

struct ManifestGroup {
  std::string name;
  std::size_t index = 0;  // position in the unpartitioned work order
};

struct ShardManifest {
  std::string dataset;
  std::string dataset_version;
  std::string semantics;
  std::string tool_version;
  std::string split;               // the --split name or "all"
  int partition_index = 0;         // this run is partition index/count
  int partition_count = 1;
  std::string partition_rule;      // how groups were dealt out
  std::size_t num_groups_total = 0;  // groups of the unpartitioned selection
  std::vector<ManifestGroup> groups;  // the groups this run covers
  std::size_t expected_samples = 0;   // camera images this run should hold
  std::vector<std::string> missing;   // keys that failed (not in any shard)
  std::vector<ShardEntry> shards;
  std::vector<ManifestSample> samples;  // in shard order
  bool complete() const { return missing.empty() && samples.size() == expected_samples; }
};

std::string ShardManifestJson(const ShardManifest& manifest);
// Throws InputError naming the file, record and field.
ShardManifest ReadShardManifest(const std::filesystem::path& path);

// `bevforge merge`: joins partition outputs (each <part>/labels.json +
// <part>/shards/{index,manifest}.json + tars) into <out>/shards/ with one
// index and manifest, samples in the unpartitioned work order (by group
// index, then each partition's own order). Shard files are hard-linked (copied
// across file systems). Throws InputError naming the partition dir and the key
// or group on: differing labels.json or dataset/semantics, partition counts
// that disagree, a partition missing or given twice, a group not covered or
// covered twice, an incomplete partition (its missing keys), a key in two
// partitions, or a shard whose size or md5 differs from its index entry.
struct MergeReport {
  std::size_t partitions = 0;
  std::size_t shards = 0;
  std::size_t samples = 0;
};
MergeReport MergeShardSets(const std::filesystem::path& out_dir,
                           const std::vector<std::filesystem::path>& part_dirs);

}  // namespace bev::records
