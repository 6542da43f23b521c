#include "pipeline/shard_output.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>

#include "core/files.h"
#include "core/check.h"
#include "core/input_error.h"

namespace bev::pipeline {
namespace {

using ojson = nlohmann::ordered_json;

ojson Matrix(const Eigen::MatrixXd& m) {
  ojson rows = ojson::array();
  for (int r = 0; r < m.rows(); ++r) {
    ojson row = ojson::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

std::string ShardUrl(const ShardOptions& options, std::size_t number) {
  char digits[16];
  std::snprintf(digits, sizeof digits, "%06zu", number);
  std::string url = options.split;
  if (options.partition.count > 1) url += "-p" + std::to_string(options.partition.index);
  return url + "-" + digits + ".tar";
}

std::filesystem::path ReceiptPath(const std::filesystem::path& out_dir, const std::string& url) {
  return out_dir / ".staging" / "shards" / (url + ".json");
}

std::uint64_t FileSizeOr0(const std::filesystem::path& path) {
  std::error_code error;
  const auto size = std::filesystem::file_size(path, error);
  return error ? 0 : size;
}

}  // namespace

OutputFormat ParseOutputFormat(const std::string& text) {
  OutputFormat format{.png = false, .shards = false};
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const std::string part = text.substr(start, comma - start);
    if (part == "png")
      format.png = true;
    else if (part == "shards")
      format.shards = true;
    else
      throw std::invalid_argument("--format: '" + part + "' is not png or shards");
    start = comma + 1;
  }
  return format;
}

Partition ParsePartition(const std::string& text) {
  Partition p;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%d/%d%c", &p.index, &p.count, &tail) != 2 || p.count < 1 ||
      p.index < 0 || p.index >= p.count)
    throw std::invalid_argument("--partition: expected I/N with 0 <= I < N, got '" + text + "'");
  return p;
}

std::vector<bool> PartitionGroups(const std::vector<std::string>& group_names,
                                  const Partition& partition) {
  std::vector<std::size_t> order(group_names.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return group_names[a] < group_names[b]; });
  std::vector<bool> in(group_names.size(), false);
  for (std::size_t rank = 0; rank < order.size(); ++rank)
    in[order[rank]] = static_cast<int>(rank % partition.count) == partition.index;
  return in;
}

std::filesystem::path StagedJsonPath(const std::filesystem::path& out_dir, const std::string& key) {
  return out_dir / ".staging" / (key + ".json");
}

std::filesystem::path StagedLabelPath(const std::filesystem::path& out_dir, const std::string& key) {
  return out_dir / ".staging" / (key + ".labels.png");
}

std::string SampleMetadataJson(const scene::Sample& sample, const scene::Camera& camera,
                               const SampleRecordContext& context) {
  // ego -> world at this camera's pose: world_from_camera * camera_from_ego.
  const geom::Rigid3 world_from_ego = camera.world_from_camera * camera.ego_from_camera.inverse();
  ojson j;
  j["format"] = "bevforge-sample-v1";
  j["key"] = camera.key;
  j["dataset"] = sample.dataset;
  j["dataset_version"] = context.dataset_version;
  j["group"] = sample.group;
  j["sample_token"] = sample.token;
  j["sample_data_token"] = camera.key;
  j["camera"] = camera.channel;
  j["timestamp"] = camera.timestamp;
  j["timestamp_unit"] = context.timestamp_unit;
  j["image_path"] = camera.image_path;
  j["image_size"] = {{"width", camera.width_px}, {"height", camera.height_px}};
  j["intrinsics"] = Matrix(camera.intrinsics);
  j["ego_from_camera"] = Matrix(camera.ego_from_camera.matrix());
  j["world_from_ego"] = Matrix(world_from_ego.matrix());
  j["world_from_camera"] = Matrix(camera.world_from_camera.matrix());
  j["grid"] = {{"frame", "camera: x right, z forward (depth), metres"},
               {"x_min_m", context.grid.x_min_m},
               {"x_max_m", context.grid.x_max_m()},
               {"z_min_m", context.grid.z_min_m},
               {"z_max_m", context.grid.z_max_m()},
               {"resolution_m", context.grid.resolution_m},
               {"rows", context.grid.rows},
               {"cols", context.grid.cols}};
  ojson classes = ojson::array();
  for (int i = 0; i < context.classes.num_classes(); ++i)
    classes.push_back({{"name", std::string(context.classes.names[i])}, {"bit", i}});
  j["classes"] = classes;
  j["invalid_bit"] = context.classes.invalid_bit();
  j["label_encoding"] = "16-bit greyscale PNG, value = sum of 2^bit, row 0 nearest (z_min)";
  j["semantics"] = context.semantics;
  j["tool"] = "bevforge";
  j["tool_version"] = context.tool_version;
  return j.dump() + "\n";
}

void DescribeManifest(const records::LabelSetDescription& description,
                      records::ShardManifest* manifest) {
  manifest->dataset = description.dataset;
  manifest->dataset_version = description.dataset_version;
  manifest->semantics = description.semantics;
  manifest->tool_version = description.tool_version;
}

PackReport PackShards(const std::filesystem::path& out_dir,
                      const std::filesystem::path& dataset_root, const ShardOptions& options,
                      const std::vector<PackItem>& items, records::ShardManifest manifest) {
  const auto start = std::chrono::steady_clock::now();
  PackReport report;
  struct Present {
    const PackItem* item;
    std::filesystem::path json;
    std::filesystem::path image;  // empty unless embedded
    std::uint64_t tar_bytes;
  };
  std::vector<Present> present;
  manifest.missing.clear();
  for (const PackItem& item : items) {
    const std::filesystem::path json = StagedJsonPath(out_dir, item.key);
    const std::uint64_t json_size = FileSizeOr0(json);
    const std::uint64_t png_size = FileSizeOr0(item.label_png);
    if (json_size == 0 || png_size == 0) {
      manifest.missing.push_back(item.key);
      continue;
    }
    std::vector<std::uint64_t> sizes = {png_size, json_size};
    std::filesystem::path image;
    if (options.embed_images) {
      const nlohmann::json meta = nlohmann::json::parse(ReadFileText(json));
      image = dataset_root / meta.at("image_path").get<std::string>();
      const std::uint64_t image_size = FileSizeOr0(image);
      if (image_size == 0) throw InputError(image, item.key, "image_path", "camera image missing or empty");
      sizes.push_back(image_size);
    }
    present.push_back({&item, json, image, records::TarSampleBytes(sizes)});
  }
  std::vector<std::uint64_t> sample_bytes;
  for (const Present& p : present) sample_bytes.push_back(p.tar_bytes);
  std::vector<std::size_t> starts = records::PlanShards(sample_bytes, options.limits);

  const std::filesystem::path shard_dir = out_dir / "shards";
  std::filesystem::create_directories(shard_dir);
  manifest.shards.clear();
  manifest.samples.clear();
  for (std::size_t s = 0; s < starts.size(); ++s) {
    const std::size_t begin = starts[s];
    const std::size_t end = s + 1 < starts.size() ? starts[s + 1] : present.size();
    const std::string url = ShardUrl(options, s);
    std::vector<std::string> keys;
    std::uint64_t predicted = records::kTarEndBytes;
    for (std::size_t i = begin; i < end; ++i) {
      keys.push_back(present[i].item->key);
      predicted += present[i].tar_bytes;
    }
    records::ShardEntry entry;
    bool kept = false;
    const std::filesystem::path receipt = ReceiptPath(out_dir, url);
    if (std::filesystem::exists(receipt)) {
      const nlohmann::json r = nlohmann::json::parse(ReadFileText(receipt), nullptr, false);
      if (r.is_object() && r.value("keys", std::vector<std::string>{}) == keys &&
          r.value("filesize", std::uint64_t{0}) == predicted &&
          FileSizeOr0(shard_dir / url) == predicted) {
        entry = {url, keys.size(), predicted, r.value("md5sum", std::string())};
        kept = !entry.md5sum.empty();
      }
    }
    if (!kept) {
      entry = records::WriteTarShard(shard_dir / url, end - begin, [&](std::size_t k) {
        const Present& p = present[begin + k];
        records::ShardSample sample{p.item->key, {}};
        sample.members.push_back({"labels.png", ReadFileBytes(p.item->label_png)});
        sample.members.push_back({"json", ReadFileBytes(p.json)});
        if (!p.image.empty()) sample.members.push_back({"jpg", ReadFileBytes(p.image)});
        return sample;
      });
      BEV_CHECK(entry.filesize == predicted);
      const ojson r = {{"url", url}, {"filesize", entry.filesize}, {"md5sum", entry.md5sum}, {"keys", keys}};
      WriteFileAtomic(receipt, r.dump() + "\n");
      ++report.shards_written;
    } else {
      ++report.shards_kept;
    }
    for (std::size_t i = begin; i < end; ++i)
      manifest.samples.push_back({present[i].item->key, s, present[i].item->group_index});
    manifest.shards.push_back(entry);
  }
  // Numbered shards of this prefix past the new end belong to an older run.
  for (std::size_t s = starts.size();; ++s) {
    const std::filesystem::path stale = shard_dir / ShardUrl(options, s);
    if (!std::filesystem::exists(stale)) break;
    std::filesystem::remove(stale);
    std::filesystem::remove(ReceiptPath(out_dir, ShardUrl(options, s)));
  }
  manifest.expected_samples = items.size();
  manifest.split = options.split;
  manifest.partition_index = options.partition.index;
  manifest.partition_count = options.partition.count;
  manifest.partition_rule = kPartitionRule;
  WriteFileAtomic(shard_dir / "index.json", records::ShardIndexJson(options.split, manifest.shards));
  WriteFileAtomic(shard_dir / "manifest.json", records::ShardManifestJson(manifest));
  report.samples = manifest.samples.size();
  report.missing = manifest.missing.size();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace bev::pipeline
