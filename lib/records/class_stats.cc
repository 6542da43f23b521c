#include "records/class_stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "core/files.h"
#include "core/input_error.h"
#include "core/check.h"
#include "records/label_reader.h"
#include "records/tar_shards.h"

namespace bev::records {
namespace {

// Fixed notation so the files are byte-identical across runs and platforms.
std::string Number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return buffer;
}

}  // namespace

void AddLabel(std::span<const std::uint64_t> cells, ClassCounts* counts) {
  const std::size_t num_classes = counts->class_names.size();
  counts->positive.resize(num_classes, 0);
  const std::uint64_t invalid = std::uint64_t{1} << num_classes;
  for (const std::uint64_t value : cells) {
    if (value & invalid) continue;
    ++counts->visible_cells;
    for (std::size_t c = 0; c < num_classes; ++c) counts->positive[c] += (value >> c) & 1u;
  }
  counts->total_cells += cells.size();
  ++counts->labels;
}

ClassCounts& ClassCounts::operator+=(const ClassCounts& more) {
  if (positive.empty()) positive.assign(more.positive.size(), 0);
  BEV_CHECK(positive.size() == more.positive.size());
  for (std::size_t c = 0; c < positive.size(); ++c) positive[c] += more.positive[c];
  visible_cells += more.visible_cells;
  total_cells += more.total_cells;
  labels += more.labels;
  return *this;
}

ClassStats ComputeClassStats(const ClassCounts& counts) {
  ClassStats stats;
  stats.counts = counts;
  stats.counts.positive.resize(counts.class_names.size(), 0);
  for (std::uint64_t positive : stats.counts.positive) {
    const double frequency =
        counts.visible_cells > 0 ? static_cast<double>(positive) / counts.visible_cells : 0.0;
    stats.frequency.push_back(frequency);
    stats.weight.push_back(frequency > 0 ? std::sqrt(1.0 / frequency) : 0.0);
  }
  return stats;
}

ClassCounts CountOutputDir(const std::filesystem::path& dir, bool* from_shards) {
  const LabelSetSpec spec = ReadLabelSetSpec(dir / "labels.json");
  ClassCounts counts;
  counts.class_names = spec.layer_names;
  const LabelListing listing = ListLabels(dir, spec);
  if (from_shards) *from_shards = listing.from_shards;
  std::vector<std::uint64_t> cells;
  if (!listing.from_shards) {
    std::vector<std::uint8_t> bytes;
    for (const LabelLocation& label : listing.labels) {
      ReadFileInto(label.file, &bytes);
      DecodeLabel(bytes, spec, label.file.string(), &cells);
      AddLabel(cells, &counts);
    }
    return counts;
  }
  // Each shard read once, its labels in member order (the counts are sums).
  const std::string label_member = "labels." + spec.file_extension();
  std::set<std::filesystem::path> shards;
  for (const LabelLocation& label : listing.labels) shards.insert(label.file);
  for (const std::filesystem::path& path : shards)
    for (const ShardSample& sample : GroupTarSamples(path, ReadTar(path)))
      for (const ShardMember& member : sample.members) {
        if (member.suffix != label_member) continue;
        DecodeLabel(member.bytes, spec, path.string() + ":" + sample.key + "." + label_member, &cells);
        AddLabel(cells, &counts);
      }
  return counts;
}

std::string ClassStatsTable(const ClassStats& stats) {
  std::ostringstream out;
  const ClassCounts& c = stats.counts;
  out << "labels: " << c.labels << ", cells: " << c.total_cells << ", visible (not INVALID): "
      << c.visible_cells << "\n";
  char line[160];
  std::snprintf(line, sizeof line, "%-4s %-22s %14s %12s %12s\n", "bit", "class", "positive",
                "prior", "weight");
  out << line;
  for (std::size_t i = 0; i < c.class_names.size(); ++i) {
    std::snprintf(line, sizeof line, "%-4zu %-22s %14llu %12s %12s%s\n", i, c.class_names[i].c_str(),
                  static_cast<unsigned long long>(c.positive[i]), Number(stats.frequency[i]).c_str(),
                  Number(stats.weight[i]).c_str(), c.positive[i] == 0 ? "  (absent)" : "");
    out << line;
  }
  return out.str();
}

std::string ClassStatsJson(const ClassStats& stats, const std::string& source) {
  nlohmann::ordered_json j;
  j["format"] = "bevforge-class-stats-v1";
  j["source"] = source;
  j["population"] = "visible cells (INVALID bit clear)";
  j["weight_rule"] = "sqrt(1 / prior); 0 for a class with no positive cell";
  j["labels"] = stats.counts.labels;
  j["total_cells"] = stats.counts.total_cells;
  j["visible_cells"] = stats.counts.visible_cells;
  nlohmann::ordered_json classes = nlohmann::ordered_json::array();
  for (std::size_t i = 0; i < stats.counts.class_names.size(); ++i)
    classes.push_back({{"name", stats.counts.class_names[i]},
                       {"bit", i},
                       {"positive_cells", stats.counts.positive[i]},
                       {"prior", stats.frequency[i]},
                       {"weight", stats.weight[i]}});
  j["classes"] = classes;
  return j.dump(2) + "\n";
}

std::string ClassStatsYaml(const ClassStats& stats) {
  std::ostringstream out;
  out << "# bevforge stats: over " << stats.counts.visible_cells
      << " visible cells; classes in bit order:";
  for (const std::string& name : stats.counts.class_names) out << " " << name;
  out << "\nclass_weights: [";
  for (std::size_t i = 0; i < stats.weight.size(); ++i)
    out << (i ? ", " : "") << Number(stats.weight[i]);
  out << "]\nprior: [";
  for (std::size_t i = 0; i < stats.frequency.size(); ++i)
    out << (i ? ", " : "") << Number(stats.frequency[i]);
  out << "]\n";
  return out.str();
}

}  // namespace bev::records
