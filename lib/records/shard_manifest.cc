#include "records/shard_manifest.h"

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "core/files.h"
#include "core/input_error.h"
#include "records/json_integer.h"

namespace bev::records {
namespace {

using ojson = nlohmann::ordered_json;

template <typename T>
T Field(const nlohmann::json& j, const char* field, const std::filesystem::path& path,
        const std::string& record) {
  const auto it = j.find(field);
  if (it == j.end()) throw InputError(path, record, field, "missing");
  if constexpr (std::is_integral_v<T>) {
    const std::optional<T> value = internal::JsonInteger<T>(*it);
    if (!value) throw InputError(path, record, field, "expected an integer in range");
    return *value;
  }
  try {
    return it->get<T>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, record, field, std::string("wrong type: ") + e.what());
  }
}

const nlohmann::json& ArrayField(const nlohmann::json& j, const char* field,
                                 const std::filesystem::path& path) {
  const auto it = j.find(field);
  if (it == j.end() || !it->is_array()) throw InputError(path, "manifest", field, "missing or not a list");
  return *it;
}

}  // namespace

std::string ShardManifestJson(const ShardManifest& m) {
  ojson j;
  j["format"] = "bevforge-shard-manifest-v1";
  j["dataset"] = m.dataset;
  j["dataset_version"] = m.dataset_version;
  j["semantics"] = m.semantics;
  j["tool_version"] = m.tool_version;
  j["split"] = m.split;
  j["partition"] = {{"index", m.partition_index},
                    {"count", m.partition_count},
                    {"rule", m.partition_rule}};
  j["num_groups_total"] = m.num_groups_total;
  ojson groups = ojson::array();
  for (const ManifestGroup& g : m.groups) groups.push_back({{"name", g.name}, {"index", g.index}});
  j["groups"] = groups;
  j["expected_samples"] = m.expected_samples;
  j["complete"] = m.complete();
  j["missing"] = m.missing;
  ojson shards = ojson::array();
  for (const ShardEntry& s : m.shards)
    shards.push_back(
        {{"url", s.url}, {"nsamples", s.nsamples}, {"filesize", s.filesize}, {"md5sum", s.md5sum}});
  j["shards"] = shards;
  ojson samples = ojson::array();
  for (const ManifestSample& s : m.samples)
    samples.push_back({{"key", s.key}, {"shard", m.shards.at(s.shard).url}, {"group_index", s.group_index}});
  j["samples"] = samples;
  return j.dump(1) + "\n";
}

ShardManifest ReadShardManifest(const std::filesystem::path& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  // Not j.value(): it throws type_error for a non-string "format".
  if (!j.is_object() || !j.contains("format") || j.at("format") != "bevforge-shard-manifest-v1")
    throw InputError(path, "manifest", "format", "expected \"bevforge-shard-manifest-v1\"");
  ShardManifest m;
  m.dataset = Field<std::string>(j, "dataset", path, "manifest");
  m.dataset_version = Field<std::string>(j, "dataset_version", path, "manifest");
  m.semantics = Field<std::string>(j, "semantics", path, "manifest");
  m.tool_version = Field<std::string>(j, "tool_version", path, "manifest");
  m.split = Field<std::string>(j, "split", path, "manifest");
  const nlohmann::json partition = Field<nlohmann::json>(j, "partition", path, "manifest");
  m.partition_index = Field<int>(partition, "index", path, "partition");
  m.partition_count = Field<int>(partition, "count", path, "partition");
  m.partition_rule = Field<std::string>(partition, "rule", path, "partition");
  if (m.partition_count < 1)
    throw InputError(path, "partition", "count",
                     std::to_string(m.partition_count) + ": must be at least 1");
  if (m.partition_index < 0 || m.partition_index >= m.partition_count)
    throw InputError(path, "partition", "index",
                     std::to_string(m.partition_index) + ": must be in 0.." +
                         std::to_string(m.partition_count - 1));
  m.num_groups_total = Field<std::size_t>(j, "num_groups_total", path, "manifest");
  const nlohmann::json& groups = ArrayField(j, "groups", path);
  for (std::size_t i = 0; i < groups.size(); ++i) {
    const std::string record = "groups[" + std::to_string(i) + "]";
    m.groups.push_back({Field<std::string>(groups[i], "name", path, record),
                        Field<std::size_t>(groups[i], "index", path, record)});
  }
  m.expected_samples = Field<std::size_t>(j, "expected_samples", path, "manifest");
  m.missing = Field<std::vector<std::string>>(j, "missing", path, "manifest");
  const nlohmann::json& shards = ArrayField(j, "shards", path);
  std::map<std::string, std::size_t> shard_by_url;
  for (std::size_t i = 0; i < shards.size(); ++i) {
    const std::string record = "shards[" + std::to_string(i) + "]";
    ShardEntry s{Field<std::string>(shards[i], "url", path, record),
                 Field<std::size_t>(shards[i], "nsamples", path, record),
                 Field<std::uint64_t>(shards[i], "filesize", path, record),
                 Field<std::string>(shards[i], "md5sum", path, record)};
    // A shard is a file beside the manifest: a url of "../../evil.tar" or
    // "/etc/x" must not make merge link, or stats read, a file elsewhere.
    if (!IsPlainFileName(s.url))
      throw InputError(path, record, "url", "'" + s.url + "' is not a plain file name");
    if (!shard_by_url.emplace(s.url, i).second)
      throw InputError(path, record, "url", "'" + s.url + "' listed twice");
    m.shards.push_back(std::move(s));
  }
  const nlohmann::json& samples = ArrayField(j, "samples", path);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::string record = "samples[" + std::to_string(i) + "]";
    const std::string url = Field<std::string>(samples[i], "shard", path, record);
    const auto it = shard_by_url.find(url);
    if (it == shard_by_url.end()) throw InputError(path, record, "shard", "'" + url + "' not in shards");
    m.samples.push_back({Field<std::string>(samples[i], "key", path, record), it->second,
                         Field<std::size_t>(samples[i], "group_index", path, record)});
  }
  return m;
}

MergeReport MergeShardSets(const std::filesystem::path& out_dir,
                           const std::vector<std::filesystem::path>& part_dirs) {
  if (part_dirs.empty()) throw std::invalid_argument("merge: no partition directories given");
  struct Part {
    std::filesystem::path dir;
    ShardManifest manifest;
  };
  std::vector<Part> parts;
  for (const auto& dir : part_dirs) parts.push_back({dir, ReadShardManifest(dir / "shards" / "manifest.json")});

  const std::string labels_json = ReadFileText(part_dirs[0] / "labels.json");
  const ShardManifest& first = parts[0].manifest;
  std::map<int, std::filesystem::path> seen_partitions;
  for (const Part& part : parts) {
    const ShardManifest& m = part.manifest;
    const std::filesystem::path manifest_path = part.dir / "shards" / "manifest.json";
    if (ReadFileText(part.dir / "labels.json") != labels_json)
      throw InputError(part.dir / "labels.json", "differs from " +
                                                     (part_dirs[0] / "labels.json").string() +
                                                     ": partitions made with other options");
    if (m.dataset != first.dataset || m.dataset_version != first.dataset_version ||
        m.semantics != first.semantics || m.split != first.split ||
        m.num_groups_total != first.num_groups_total || m.partition_rule != first.partition_rule)
      throw InputError(manifest_path, "manifest", "dataset/split/semantics",
                       "does not match " + parts[0].dir.string());
    if (m.partition_count != first.partition_count)
      throw InputError(manifest_path, "partition", "count",
                       std::to_string(m.partition_count) + " partitions, but " +
                           parts[0].dir.string() + " has " + std::to_string(first.partition_count));
    if (!seen_partitions.emplace(m.partition_index, part.dir).second)
      throw InputError(manifest_path, "partition", "index",
                       "partition " + std::to_string(m.partition_index) + " given twice (also " +
                           seen_partitions[m.partition_index].string() + ")");
    if (!m.missing.empty())
      throw InputError(manifest_path, m.missing.front(), "missing",
                       "partition incomplete: " + std::to_string(m.missing.size()) +
                           " sample(s) failed, first key '" + m.missing.front() +
                           "'; rerun that partition");
    if (m.samples.size() != m.expected_samples)
      throw InputError(manifest_path, "manifest", "samples",
                       std::to_string(m.samples.size()) + " samples, expected " +
                           std::to_string(m.expected_samples));
  }
  for (int i = 0; i < first.partition_count; ++i)
    if (!seen_partitions.count(i))
      throw InputError(part_dirs[0], "partition", "index",
                       "partition " + std::to_string(i) + " of " +
                           std::to_string(first.partition_count) + " not given (gap)");

  std::map<std::size_t, std::string> group_owner;  // group index -> part dir
  for (const Part& part : parts)
    for (const ManifestGroup& g : part.manifest.groups)
      if (!group_owner.emplace(g.index, part.dir.string()).second)
        throw InputError(part.dir / "shards" / "manifest.json", g.name, "groups",
                         "group '" + g.name + "' also in " + group_owner[g.index]);
  for (std::size_t g = 0; g < first.num_groups_total; ++g)
    if (!group_owner.count(g))
      throw InputError(part_dirs[0], std::to_string(g), "groups",
                       "group " + std::to_string(g) + " of " +
                           std::to_string(first.num_groups_total) + " in no partition (gap)");

  std::map<std::string, std::string> key_owner;
  for (const Part& part : parts)
    for (const ManifestSample& s : part.manifest.samples)
      if (!key_owner.emplace(s.key, part.dir.string()).second)
        throw InputError(part.dir / "shards" / "manifest.json", s.key, "samples",
                         "key '" + s.key + "' duplicated (also in " + key_owner[s.key] + ")");

  ShardManifest merged = first;
  merged.partition_index = 0;
  merged.partition_count = 1;
  merged.partition_rule = first.partition_rule + "; merged from " +
                          std::to_string(first.partition_count) + " partitions";
  merged.groups.clear();
  merged.shards.clear();
  merged.samples.clear();
  merged.expected_samples = 0;
  const std::filesystem::path shard_dir = out_dir / "shards";
  std::filesystem::create_directories(shard_dir);
  // Partitions in index order, so the merged shard list is deterministic.
  std::vector<const Part*> ordered;
  for (const auto& [index, dir] : seen_partitions)
    for (const Part& part : parts)
      if (part.dir == dir) ordered.push_back(&part);
  struct Placed {
    std::size_t group_index;
    std::size_t part_order;  // position in the merged concatenation
    ManifestSample sample;
  };
  std::vector<Placed> placed;
  for (const Part* part : ordered) {
    const ShardManifest& m = part->manifest;
    const std::size_t shard_base = merged.shards.size();
    for (const ShardEntry& s : m.shards) {
      const std::filesystem::path source = part->dir / "shards" / s.url;
      std::error_code size_error;
      const auto size = std::filesystem::file_size(source, size_error);
      if (size_error || size != s.filesize || FileMd5(source) != s.md5sum)
        throw InputError(source, s.url, "md5sum", "shard differs from its manifest entry");
      const std::filesystem::path target = shard_dir / s.url;
      if (std::filesystem::is_symlink(target))
        throw InputError(target, s.url, "url", "a symlink is in the way; refusing to write through it");
      if (std::filesystem::exists(target)) {
        if (FileMd5(target) != s.md5sum)
          throw InputError(target, s.url, "md5sum", "a different shard of this name is already in the output");
      } else {
        std::error_code link_error;
        std::filesystem::create_hard_link(source, target, link_error);
        if (link_error) std::filesystem::copy_file(source, target);
      }
      merged.shards.push_back(s);
    }
    for (const ManifestGroup& g : m.groups) merged.groups.push_back(g);
    for (const ManifestSample& s : m.samples) {
      ManifestSample moved = s;
      moved.shard += shard_base;
      placed.push_back({s.group_index, placed.size(), moved});
    }
    merged.expected_samples += m.expected_samples;
  }
  std::stable_sort(placed.begin(), placed.end(),
                   [](const Placed& a, const Placed& b) { return a.group_index < b.group_index; });
  for (const Placed& p : placed) merged.samples.push_back(p.sample);
  std::sort(merged.groups.begin(), merged.groups.end(),
            [](const ManifestGroup& a, const ManifestGroup& b) { return a.index < b.index; });

  WriteFileAtomic(out_dir / "labels.json", labels_json);
  WriteFileAtomic(shard_dir / "index.json", ShardIndexJson(merged.split, merged.shards));
  WriteFileAtomic(shard_dir / "manifest.json", ShardManifestJson(merged));
  return {parts.size(), merged.shards.size(), merged.samples.size()};
}

}  // namespace bev::records
