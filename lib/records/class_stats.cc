#include "records/class_stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/files.h"
#include "core/input_error.h"
#include "records/json_integer.h"
#include "imageio/png.h"
#include "records/label_png.h"
#include "records/shard_manifest.h"
#include "records/tar_shards.h"

namespace bev::records {
namespace {

struct LabelSetInfo {
  std::vector<std::string> class_names;
  GridSpec grid;
};

LabelSetInfo ReadLabelSetInfo(const std::filesystem::path& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFileText(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
  LabelSetInfo info;
  // Integers through JsonInteger: get<int>() of 1e300 is undefined behaviour.
  const auto integer = [&path](const nlohmann::json& value, const char* field) {
    const std::optional<int> v = internal::JsonInteger<int>(value);
    if (!v) throw InputError(path, "labels", field, "expected an integer in range");
    return *v;
  };
  try {
    const nlohmann::json& classes = j.at("classes");
    for (std::size_t i = 0; i < classes.size(); ++i) {
      if (integer(classes[i].at("bit"), "bit") != static_cast<int>(i))
        throw InputError(path, i, "bit", "classes must be listed in bit order");
      info.class_names.push_back(classes[i].at("name").get<std::string>());
    }
    if (integer(j.at("invalid_bit"), "invalid_bit") != static_cast<int>(info.class_names.size()))
      throw InputError(path, "labels", "invalid_bit", "expected the bit after the last class");
    const nlohmann::json& grid = j.at("grid");
    info.grid.x_min_m = grid.at("x_min_m").get<double>();
    info.grid.z_min_m = grid.at("z_min_m").get<double>();
    info.grid.resolution_m = grid.at("resolution_m").get<double>();
    info.grid.rows = integer(grid.at("rows"), "rows");
    info.grid.cols = integer(grid.at("cols"), "cols");
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "labels", "classes/grid", e.what());
  }
  return info;
}

// Fixed notation so the files are byte-identical across runs and platforms.
std::string Number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return buffer;
}

}  // namespace

void AddLabel(const LabelBits& label, ClassCounts* counts) {
  const std::size_t num_classes = counts->class_names.size();
  counts->positive.resize(num_classes, 0);
  const std::uint16_t invalid = static_cast<std::uint16_t>(1u << num_classes);
  const std::size_t cells = label.size();
  const std::uint16_t* data = label.data();
  for (std::size_t i = 0; i < cells; ++i) {
    const std::uint16_t value = data[i];
    if (value & invalid) continue;
    ++counts->visible_cells;
    for (std::size_t c = 0; c < num_classes; ++c) counts->positive[c] += (value >> c) & 1u;
  }
  counts->total_cells += cells;
  ++counts->labels;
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
  const LabelSetInfo info = ReadLabelSetInfo(dir / "labels.json");
  ClassCounts counts;
  counts.class_names = info.class_names;
  const std::filesystem::path manifest_path = dir / "shards" / "manifest.json";
  const bool shards = std::filesystem::exists(manifest_path);
  if (from_shards) *from_shards = shards;
  if (shards) {
    const ShardManifest manifest = ReadShardManifest(manifest_path);
    for (const ShardEntry& entry : manifest.shards) {
      const std::filesystem::path path = dir / "shards" / entry.url;
      for (const ShardSample& sample : GroupTarSamples(path, ReadTar(path)))
        for (const ShardMember& member : sample.members) {
          if (member.suffix != "labels.png") continue;
          const std::string source = path.string() + ":" + sample.key + ".labels.png";
          const imageio::Image image =
              imageio::DecodePng(member.bytes, source, {info.grid.cols, info.grid.rows});
          if (image.channels != 1 || image.bit_depth != 16 || image.width != info.grid.cols ||
              image.height != info.grid.rows)
            throw InputError(path, sample.key, "labels.png", "not a label of the grid in labels.json");
          LabelBits label(info.grid);
          std::copy(image.samples.begin(), image.samples.end(), label.data());
          AddLabel(label, &counts);
        }
    }
    return counts;
  }
  // Sorted paths: the walk order must not depend on the file system.
  std::vector<std::filesystem::path> pngs;
  for (auto it = std::filesystem::recursive_directory_iterator(dir);
       it != std::filesystem::recursive_directory_iterator(); ++it) {
    const std::string name = it->path().filename().string();
    if (it->is_directory() && (name.starts_with(".") || name == "shards")) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file() && it->path().extension() == ".png" && !IsAtomicTempName(it->path()))
      pngs.push_back(it->path());
  }
  std::sort(pngs.begin(), pngs.end());
  for (const auto& path : pngs) AddLabel(ReadLabelPng(path, info.grid), &counts);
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
