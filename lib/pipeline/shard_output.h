#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "core/class_list.h"
#include "core/grid_spec.h"
#include "records/labels_json.h"
#include "records/shard_manifest.h"
#include "records/tar_shards.h"
#include "scene/sample.h"

namespace bev::pipeline {

// What a generate run writes: the PNG layout, tar shards, or both
// (`--format png|shards|png,shards`).
struct OutputFormat {
  bool png = true;
  bool shards = false;
};
// Parses "png", "shards", "png,shards" (either order); throws std::invalid_argument.
OutputFormat ParseOutputFormat(const std::string& text);

// Worker `index` of `count` (`--partition I/N`).
struct Partition {
  int index = 0;
  int count = 1;
};
// Parses "I/N" with 0 <= I < N; throws std::invalid_argument.
Partition ParsePartition(const std::string& text);
// The rule, recorded in every manifest: groups (scenes / logs) sorted by name
// are dealt round-robin, so each worker gets whole groups and the split does
// not depend on the order a list file gives them in.
inline constexpr const char* kPartitionRule = "round-robin over group names sorted bytewise";
// in_partition[g] for the groups of the whole selection, in work order.
std::vector<bool> PartitionGroups(const std::vector<std::string>& group_names,
                                  const Partition& partition);

struct ShardOptions {
  records::ShardLimits limits;
  bool embed_images = false;  // add <key>.jpg, the camera image bytes
  std::string split = "all";  // shard name prefix: the --split name or "all"
  Partition partition;
};

// Per-sample files the parallel phase writes and the packing phase reads:
// <out>/.staging/<key>.json (written last, it marks the sample complete) and,
// when the PNG layout is not wanted, <out>/.staging/<key>.labels.png.
std::filesystem::path StagedJsonPath(const std::filesystem::path& out_dir, const std::string& key);
std::filesystem::path StagedLabelPath(const std::filesystem::path& out_dir, const std::string& key);

// What <key>.json says beside the labels (schemas/sample-metadata.schema.json).
struct SampleRecordContext {
  std::string dataset_version;
  std::string semantics;
  std::string tool_version;
  std::string timestamp_unit;  // "us" (nuScenes) | "ns" (Argoverse)
  GridSpec grid;
  ClassList classes;
};
std::string SampleMetadataJson(const scene::Sample& sample, const scene::Camera& camera,
                               const SampleRecordContext& context);

// One camera image to pack, in the run's deterministic order.
struct PackItem {
  std::string key;
  std::filesystem::path label_png;
  std::size_t group_index = 0;
};

struct PackReport {
  std::size_t shards_written = 0;
  std::size_t shards_kept = 0;  // complete from an earlier run, verified, skipped
  std::size_t samples = 0;
  std::size_t missing = 0;
  double seconds = 0;
};

// Copies what labels.json says about the run into the manifest header.
void DescribeManifest(const records::LabelSetDescription& description,
                      records::ShardManifest* manifest);

// The sequential phase: packs the staged samples of `items` (those whose
// staged json exists; the rest are listed as missing) into
// <out>/shards/<split>[-p<I>]-NNNNNN.tar under `options.limits`, and writes
// <out>/shards/index.json (wids) and manifest.json. `manifest` carries the
// header fields and groups; shards, samples and missing are filled here.
// Resumable: each shard is written temp+rename, followed by a receipt in
// <out>/.staging/shards/; a rerun keeps a shard whose receipt lists the same
// keys and whose file has the receipt's size, and deletes numbered shards past
// the new end. `dataset_root` resolves image paths for embed_images.
PackReport PackShards(const std::filesystem::path& out_dir,
                      const std::filesystem::path& dataset_root, const ShardOptions& options,
                      const std::vector<PackItem>& items, records::ShardManifest manifest);

}  // namespace bev::pipeline
