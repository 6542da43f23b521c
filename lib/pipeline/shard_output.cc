#include "pipeline/shard_output.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <future>
#include <nlohmann/json.hpp>
#include <numeric>
#include <stdexcept>
#include <string_view>

#include "core/check.h"
#include "core/files.h"
#include "core/input_error.h"

namespace bev::pipeline {
namespace {

using ojson = nlohmann::ordered_json;

// Appends to *out what ojson(v).dump() would write, for the per-sample
// fields: the same number formatter (nlohmann's, Grisu2) and string escaping,
// without building a DOM per sample.
void AppendJson(std::string* out, double v) {
  if (!std::isfinite(v)) {
    *out += "null";
    return;
  }
  char digits[64];
  *out += std::string_view(digits, nlohmann::detail::to_chars(digits, digits + sizeof digits, v) - digits);
}
void AppendJson(std::string* out, std::int64_t v) { *out += std::to_string(v); }
void AppendJson(std::string* out, const std::string& v) { *out += ojson(v).dump(); }
template <typename Derived>
void AppendJson(std::string* out, const Eigen::MatrixBase<Derived>& m) {
  *out += '[';
  for (int r = 0; r < m.rows(); ++r) {
    *out += r ? ",[" : "[";
    for (int c = 0; c < m.cols(); ++c) {
      if (c) *out += ',';
      AppendJson(out, m(r, c));
    }
    *out += ']';
  }
  *out += ']';
}
// `"name":value` after a comma, or after the opening brace for the first.
template <typename T>
void AppendMember(std::string* out, std::string_view name, const T& value) {
  *out += out->back() == '{' ? "\"" : ",\"";
  *out += name;
  *out += "\":";
  AppendJson(out, value);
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

std::string SampleMetadataJson(const scene::Sample& sample, const scene::Camera& camera,
                               const SampleRecordContext& context) {
  // ego -> world at this camera's pose: world_from_camera * camera_from_ego.
  const geom::Rigid3 world_from_ego = camera.world_from_camera * camera.ego_from_camera.inverse();
  std::string text = "{";
  text.reserve(2048);
  AppendMember(&text, "format", std::string("bevforge-sample-v1"));
  AppendMember(&text, "key", camera.key);
  AppendMember(&text, "dataset", sample.dataset);
  AppendMember(&text, "dataset_version", context.dataset_version);
  AppendMember(&text, "group", sample.group);
  AppendMember(&text, "sample_token", sample.token);
  AppendMember(&text, "sample_data_token", camera.key);
  AppendMember(&text, "camera", camera.channel);
  AppendMember(&text, "timestamp", camera.timestamp);
  AppendMember(&text, "timestamp_unit", context.timestamp_unit);
  AppendMember(&text, "image_path", camera.image_path);
  text += ",\"image_size\":{";
  AppendMember(&text, "width", std::int64_t{camera.width_px});
  AppendMember(&text, "height", std::int64_t{camera.height_px});
  text += '}';
  AppendMember(&text, "intrinsics", camera.intrinsics);
  AppendMember(&text, "ego_from_camera", camera.ego_from_camera.matrix());
  AppendMember(&text, "world_from_ego", world_from_ego.matrix());
  AppendMember(&text, "world_from_camera", camera.world_from_camera.matrix());
  // The fields every sample of the run shares, serialised once.
  std::call_once(context.constant_fields_once, [&context] {
    ojson shared;
    shared["grid"] = {{"frame", "camera: x right, z forward (depth), metres"},
                 {"x_min_m", context.grid.x_min_m},
                 {"x_max_m", context.grid.x_max_m()},
                 {"z_min_m", context.grid.z_min_m},
                 {"z_max_m", context.grid.z_max_m()},
                 {"resolution_m", context.grid.resolution_m},
                 {"rows", context.grid.rows},
                 {"cols", context.grid.cols}};
    ojson classes = ojson::array();
    for (std::size_t i = 0; i < context.classes.size(); ++i)
      classes.push_back({{"name", context.classes[i]}, {"bit", i}});
    shared["classes"] = classes;
    shared["invalid_bit"] = context.classes.size();
    shared["label_encoding"] =
        context.encoding == records::LabelEncoding::kPng16
            ? "16-bit greyscale PNG, value = sum of 2^bit, row 0 nearest (z_min)"
            : std::string(".npy ") +
                  (context.encoding == records::LabelEncoding::kNpyU32 ? "<u4" : "<u8") +
                  " [rows, cols], value = sum of 2^bit, row 0 nearest (z_min)";
    shared["semantics"] = context.semantics;
    shared["tool"] = "bevforge";
    shared["tool_version"] = context.tool_version;
    const std::string dumped = shared.dump();
    context.constant_fields_json = dumped.substr(1, dumped.size() - 2);  // without { }
  });
  text += ',';
  text += context.constant_fields_json;
  text += "}\n";
  return text;
}

std::string GroundSampleMetadataJson(const scene::Sample& sample, const std::string& key,
                                     const geom::View& view, const SampleRecordContext& context) {
  const auto matrix = [](const auto& m) {
    ojson rows = ojson::array();
    for (int r = 0; r < m.rows(); ++r) {
      ojson row = ojson::array();
      for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
      rows.push_back(row);
    }
    return rows;
  };
  ojson j;
  j["format"] = "bevforge-sample-v2";
  j["key"] = key;
  j["dataset"] = sample.dataset;
  j["dataset_version"] = context.dataset_version;
  j["group"] = sample.group;
  j["location"] = sample.location;
  j["sample_token"] = sample.token;
  j["timestamp"] = sample.timestamp;
  j["timestamp_unit"] = context.timestamp_unit;
  j["world_from_ego"] = matrix(sample.world_from_ego.matrix());
  j["ego_from_lidar"] = matrix(sample.ego_from_lidar.matrix());
  j["world_from_view"] = matrix(view.world_from_view.matrix());
  ojson cameras = ojson::array();
  for (const scene::Camera& camera : sample.cameras)
    cameras.push_back({{"channel", camera.channel},
                       {"key", camera.key},
                       {"image_path", camera.image_path},
                       {"timestamp", camera.timestamp},
                       {"image_size", {{"width", camera.width_px}, {"height", camera.height_px}}},
                       {"intrinsics", matrix(camera.intrinsics)},
                       {"ego_from_camera", matrix(camera.ego_from_camera.matrix())},
                       {"world_from_camera", matrix(camera.world_from_camera.matrix())}});
  j["cameras"] = cameras;
  if (context.view) {
    const geom::GroundGrid& g = context.view->ground;
    j["view"] = {{"frame", std::string(geom::ViewFrameName(context.view->frame))},
                 {"x_min_m", g.x_min_m}, {"x_max_m", g.x_max_m},
                 {"y_min_m", g.y_min_m}, {"y_max_m", g.y_max_m},
                 {"resolution_m", g.resolution_m}, {"nx", g.nx()}, {"ny", g.ny()},
                 {"index", "[i, j]: i along x from x_min, j along y from y_min"}};
  }
  j["layers"] = context.classes;
  j["invalid_bit"] = context.classes.size();
  j["label_encoding"] = context.encoding == records::LabelEncoding::kPng16 ? "png16"
                        : context.encoding == records::LabelEncoding::kNpyU32 ? "npy-uint32"
                                                                               : "npy-uint64";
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

ShardStream::ShardStream(const std::filesystem::path& out_dir,
                         const std::filesystem::path& dataset_root, const ShardOptions& options,
                         std::vector<std::vector<std::string>> item_keys,
                         std::vector<std::size_t> item_groups, records::ShardManifest manifest)
    : out_dir_(out_dir),
      dataset_root_(dataset_root),
      options_(options),
      item_keys_(std::move(item_keys)),
      item_groups_(std::move(item_groups)),
      manifest_(std::move(manifest)),
      cutter_(options.limits) {
  BEV_CHECK(item_keys_.size() == item_groups_.size());
  std::vector<std::pair<const std::string*, std::size_t>> flat;  // key, item
  for (std::size_t i = 0; i < item_keys_.size(); ++i) {
    item_first_key_.push_back(flat.size());
    for (const std::string& key : item_keys_[i]) flat.emplace_back(&key, i);
  }
  num_keys_ = flat.size();
  manifest_.missing.clear();
  manifest_.shards.clear();
  manifest_.samples.clear();

  // Keep the leading shards an earlier run finished, as long as each holds
  // exactly the keys this run would put there and was closed the same way.
  const std::filesystem::path shard_dir = out_dir_ / "shards";
  std::size_t pos = 0;
  for (std::size_t s = 0;; ++s) {
    const std::string url = Url(s);
    const std::filesystem::path receipt = ReceiptPath(out_dir_, url);
    if (!std::filesystem::exists(receipt)) break;
    const nlohmann::json r = nlohmann::json::parse(ReadFileText(receipt), nullptr, false);
    if (!r.is_object() || r.value("max_samples", std::size_t{0}) != options_.limits.max_samples ||
        r.value("max_bytes", std::uint64_t{0}) != options_.limits.max_bytes ||
        r.value("embed_images", !options_.embed_images) != options_.embed_images)
      break;
    const std::vector<std::string> keys = r.value("keys", std::vector<std::string>{});
    if (keys.empty() || pos + keys.size() > flat.size()) break;
    bool same = true;
    for (std::size_t k = 0; k < keys.size() && same; ++k) same = keys[k] == *flat[pos + k].first;
    const std::size_t end = pos + keys.size();
    const nlohmann::json next = r.value("next_key", nlohmann::json());
    same = same && (next.is_null() ? end == flat.size()
                                   : next.is_string() && end < flat.size() &&
                                         next.get<std::string>() == *flat[end].first);
    const std::uint64_t filesize = r.value("filesize", std::uint64_t{0});
    const std::string md5 = r.value("md5sum", std::string());
    if (!same || md5.empty() || filesize == 0 || FileSizeOr0(shard_dir / url) != filesize) break;
    manifest_.shards.push_back({url, keys.size(), filesize, md5});
    for (std::size_t k = pos; k < end; ++k)
      manifest_.samples.push_back({*flat[k].first, s, item_groups_[flat[k].second]});
    pos = end;
    ++report_.shards_kept;
  }
  packed_keys_ = pos;
  num_shards_ = manifest_.shards.size();
  // Whatever follows the kept shards is written again: drop it now, so a
  // stale shard can never be mistaken for part of this run.
  for (std::size_t s = manifest_.shards.size();; ++s) {
    const std::filesystem::path receipt = ReceiptPath(out_dir_, Url(s));
    const std::filesystem::path shard = shard_dir / Url(s);
    if (!std::filesystem::exists(receipt) && !std::filesystem::exists(shard)) break;
    std::filesystem::remove(receipt);
    std::filesystem::remove(shard);
  }
}

ShardStream::~ShardStream() = default;

std::string ShardStream::Url(std::size_t number) const { return ShardUrl(options_, number); }

bool ShardStream::ItemPacked(std::size_t i) const {
  return item_first_key_[i] + item_keys_[i].size() <= packed_keys_;
}

std::vector<std::uint8_t> ShardStream::ImageBytes(const std::string& image_path) const {
  if (!options_.embed_images) return {};
  const std::filesystem::path path = dataset_root_ / image_path;
  // The readers check their paths; this guards the bytes that leave in a shard.
  if (!ResolvesInside(dataset_root_, image_path))
    throw InputError(path, "camera image path resolves outside the dataset root");
  std::vector<std::uint8_t> bytes = ReadFileBytes(path);
  if (bytes.empty()) throw InputError(path, "camera image is empty");
  return bytes;
}

void ShardStream::Submit(std::size_t i, std::vector<records::ShardSample> samples) {
  BEV_CHECK(i < item_keys_.size() && samples.size() == item_keys_[i].size());
  for (std::size_t k = 0; k < samples.size(); ++k) BEV_CHECK(samples[k].key == item_keys_[i][k]);
  std::lock_guard lock(mutex_);
  ready_.emplace(i, std::move(samples));
  Drain();
}

void ShardStream::SubmitNothing(std::size_t i) {
  BEV_CHECK(i < item_keys_.size());
  std::lock_guard lock(mutex_);
  ready_.emplace(i, std::nullopt);
  Drain();
}

void ShardStream::Drain() {
  const auto start = std::chrono::steady_clock::now();
  for (auto it = ready_.find(next_item_); it != ready_.end(); it = ready_.find(next_item_)) {
    const std::size_t i = next_item_;
    const std::size_t first = item_first_key_[i];
    for (std::size_t k = 0; k < item_keys_[i].size(); ++k) {
      if (first + k < packed_keys_) continue;  // in a kept shard
      if (!it->second) {
        manifest_.missing.push_back(item_keys_[i][k]);
        continue;
      }
      if (!error_.empty()) continue;  // a write failed: finish labelling, report at Finish
      try {
        Append((*it->second)[k], i);
      } catch (const std::exception& e) {
        error_ = e.what();
        shard_.reset();
      }
    }
    ready_.erase(it);
    ++next_item_;
  }
  report_.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void ShardStream::Append(const records::ShardSample& sample, std::size_t item) {
  std::vector<std::uint64_t> sizes;
  for (const records::ShardMember& member : sample.members) sizes.push_back(member.bytes.size());
  if (cutter_.StartsShard(records::TarSampleBytes(sizes))) {
    if (shard_) CloseShard(&sample.key);
    shard_ = std::make_unique<records::TarShardWriter>(out_dir_ / "shards" / Url(num_shards_));
    ++num_shards_;
    shard_keys_.clear();
  }
  shard_->Add(sample);
  shard_keys_.push_back(sample.key);
  manifest_.samples.push_back({sample.key, num_shards_ - 1, item_groups_[item]});
}

void ShardStream::CloseShard(const std::string* next_key) {
  // The fsync, rename and receipt run beside the labelling: a worker holding
  // the stream's lock must not wait for the disk.
  ojson receipt = {{"max_samples", options_.limits.max_samples},
                   {"max_bytes", options_.limits.max_bytes},
                   {"embed_images", options_.embed_images},
                   {"next_key", next_key ? ojson(*next_key) : ojson()},
                   {"keys", std::move(shard_keys_)}};
  shard_keys_.clear();
  closing_.push_back(std::async(
      std::launch::async,
      [writer = std::move(shard_), receipt = std::move(receipt), out_dir = out_dir_]() mutable {
        const records::ShardEntry entry = writer->Close();
        receipt["url"] = entry.url;
        receipt["filesize"] = entry.filesize;
        receipt["md5sum"] = entry.md5sum;
        WriteFileAtomic(ReceiptPath(out_dir, entry.url), receipt.dump() + "\n");
        return entry;
      }));
  ++report_.shards_written;
}

PackReport ShardStream::Finish() {
  std::lock_guard lock(mutex_);
  // Items never handed in (a run stopped by a failure) are missing.
  for (std::size_t i = next_item_; i < item_keys_.size(); ++i) ready_.emplace(i, std::nullopt);
  Drain();
  if (!error_.empty()) throw std::runtime_error("writing shards: " + error_);
  if (shard_) CloseShard(nullptr);
  for (std::future<records::ShardEntry>& closed : closing_) manifest_.shards.push_back(closed.get());
  closing_.clear();
  // Numbered shards of this prefix past the new end belong to an older run.
  const std::filesystem::path shard_dir = out_dir_ / "shards";
  std::filesystem::create_directories(shard_dir);
  for (std::size_t s = manifest_.shards.size();; ++s) {
    const std::filesystem::path stale = shard_dir / Url(s);
    if (!std::filesystem::exists(stale)) break;
    std::filesystem::remove(stale);
    std::filesystem::remove(ReceiptPath(out_dir_, Url(s)));
  }
  manifest_.expected_samples = num_keys_;
  manifest_.split = options_.split;
  manifest_.partition_index = options_.partition.index;
  manifest_.partition_count = options_.partition.count;
  manifest_.partition_rule = kPartitionRule;
  WriteFileAtomic(shard_dir / "index.json", records::ShardIndexJson(options_.split, manifest_.shards));
  WriteFileAtomic(shard_dir / "manifest.json", records::ShardManifestJson(manifest_));
  report_.samples = manifest_.samples.size();
  report_.missing = manifest_.missing.size();
  return report_;
}

}  // namespace bev::pipeline
