#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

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

// What <key>.json says beside the labels (schemas/sample-metadata.schema.json).
struct SampleRecordContext {
  std::string dataset_version;
  std::string semantics;
  std::string tool_version;
  std::string timestamp_unit;  // "us" (nuScenes) | "ns" (Argoverse)
  GridSpec grid;                     // camera views
  std::vector<std::string> classes;  // the layer names, in bit order
  // For ego/lidar views (bevforge-sample-v2): the view and the encoding, as in
  // labels.json.
  std::optional<records::LabelSetDescription::View> view;
  records::LabelEncoding encoding = records::LabelEncoding::kPng16;
  // Filled by the first SampleMetadataJson call: the grid, class, semantics
  // and tool fields every sample shares, as JSON members.
  mutable std::once_flag constant_fields_once{};
  mutable std::string constant_fields_json{};
};
// <key>.json of a camera view's label (bevforge-sample-v1).
std::string SampleMetadataJson(const scene::Sample& sample, const scene::Camera& camera,
                               const SampleRecordContext& context);
// <key>.json of an ego/lidar view's label (bevforge-sample-v2): the sample's
// poses, the view and its world_from_view, the layers, and every camera (image
// path, intrinsics, ego_from_camera, world_from_camera, timestamp), which is
// what a multi-camera trainer reads.
std::string GroundSampleMetadataJson(const scene::Sample& sample, const std::string& key,
                                     const geom::View& view, const SampleRecordContext& context);

struct PackReport {
  std::size_t shards_written = 0;
  std::size_t shards_kept = 0;  // complete from an earlier run, verified, skipped
  std::size_t samples = 0;
  std::size_t missing = 0;
  double seconds = 0;  // spent writing shards, within the label phase
};

// Copies what labels.json says about the run into the manifest header.
void DescribeManifest(const records::LabelSetDescription& description,
                      records::ShardManifest* manifest);

// The shards of one run, written while the labels are made: workers hand in
// each item's samples in any order and they go into the tars in item order,
// so the shards are the same at any --jobs. Shards close by
// records::ShardCutter and are named <out>/shards/<split>[-p<I>]-NNNNNN.tar;
// Finish() writes <out>/shards/index.json (wids) and manifest.json.
//
// Resumable: each closed shard gets a receipt, <out>/.staging/shards/<url>.json,
// with its keys, size, md5, limits and the key that started the next shard.
// A rerun keeps the leading shards whose receipts match the keys this run
// would write there (and whose files have the receipt's size); ItemPacked()
// then tells which items need no labelling for the shards. Everything after
// the kept shards is written again. A shard open when the run stops is lost
// (its temp file is removed, or swept by the next run after kill -9).
class ShardStream {
 public:
  // item_keys[i]: the sample keys of work item i in camera order;
  // item_groups[i]: its group's index in the unpartitioned order. `manifest`
  // carries the header fields and groups. `dataset_root` resolves
  // LabelOutput image paths for options.embed_images.
  ShardStream(const std::filesystem::path& out_dir, const std::filesystem::path& dataset_root,
              const ShardOptions& options, std::vector<std::vector<std::string>> item_keys,
              std::vector<std::size_t> item_groups, records::ShardManifest manifest);
  ~ShardStream();
  ShardStream(const ShardStream&) = delete;
  ShardStream& operator=(const ShardStream&) = delete;

  // True when every key of item i is in a shard kept from an earlier run.
  bool ItemPacked(std::size_t i) const;
  // Item i's samples, one per key of item_keys[i] in that order (members
  // labels.png, json and, when embedding, jpg). Thread-safe; a sample whose
  // key a kept shard already holds is ignored.
  void Submit(std::size_t i, std::vector<records::ShardSample> samples);
  // Item i is skipped (ItemPacked) or failed: its unpacked keys are missing.
  void SubmitNothing(std::size_t i);
  // Reads the camera image of `image_path` (relative to the dataset root) for
  // embedding, or returns nothing when images are not embedded.
  std::vector<std::uint8_t> ImageBytes(const std::string& image_path) const;
  bool embeds_images() const { return options_.embed_images; }

  // After every worker has stopped: items never handed in count as missing;
  // closes the last shard, removes numbered shards past it, writes the index
  // and manifest. Throws what a shard write threw during the run.
  PackReport Finish();

 private:
  void Drain();  // with mutex_ held: writes the consecutive items ready
  void Append(const records::ShardSample& sample, std::size_t item);
  void CloseShard(const std::string* next_key);
  std::string Url(std::size_t number) const;

  std::filesystem::path out_dir_;
  std::filesystem::path dataset_root_;
  ShardOptions options_;
  std::vector<std::vector<std::string>> item_keys_;
  std::vector<std::size_t> item_groups_;
  std::vector<std::size_t> item_first_key_;  // position of item i's first key
  std::size_t num_keys_ = 0;
  std::size_t packed_keys_ = 0;  // keys [0, packed_keys_) are in kept shards
  records::ShardManifest manifest_;
  PackReport report_;

  std::mutex mutex_;
  std::size_t next_item_ = 0;  // the next item to write
  std::map<std::size_t, std::optional<std::vector<records::ShardSample>>> ready_;
  records::ShardCutter cutter_;
  std::unique_ptr<records::TarShardWriter> shard_;  // the open shard, if any
  std::vector<std::string> shard_keys_;
  std::size_t num_shards_ = 0;  // kept, closing and open
  // Shards closing in the background, in order; destroying a future waits
  // for its close, so a shard closed before a stop is always complete.
  std::vector<std::future<records::ShardEntry>> closing_;
  std::string error_;  // the first write failure
};

}  // namespace bev::pipeline
