#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>


namespace bev::records {

// Per-class cell counts over VISIBLE cells only (INVALID bit clear), the
// population the paper's loss is computed on.
struct ClassCounts {
  std::vector<std::string> class_names;  // bit order
  std::vector<std::uint64_t> positive;   // visible cells with the class bit set
  std::uint64_t visible_cells = 0;
  std::uint64_t total_cells = 0;
  std::size_t labels = 0;

  double VisibleFraction() const {
    return total_cells == 0 ? 0.0 : static_cast<double>(visible_cells) / total_cells;
  }
  // Fraction of visible cells in class c (0 when nothing is visible).
  double ClassFraction(std::size_t c) const {
    return visible_cells == 0 ? 0.0 : static_cast<double>(positive[c]) / visible_cells;
  }
  // Adds `more` (the same classes).
  ClassCounts& operator+=(const ClassCounts& more);
};

// Adds one label, one word per cell (records/label_reader.h DecodeLabel);
// bit `class_names.size()` is INVALID.
void AddLabel(std::span<const std::uint64_t> cells, ClassCounts* counts);

// What the paper's config takes: prior = frequency = positive / visible, and
// class weight = sqrt(1 / frequency). A class with no positive cell has
// frequency 0 and weight 0 (it contributes no positive term; marked absent).
struct ClassStats {
  ClassCounts counts;
  std::vector<double> frequency;
  std::vector<double> weight;
};
ClassStats ComputeClassStats(const ClassCounts& counts);

// Counts every label of an output dir (any view and encoding), the labels
// records/label_reader.h ListLabels finds: from its shards when
// <dir>/shards/manifest.json exists (`from_shards` says which), else from the
// PNG / .npy layout. Layers and grid come from <dir>/labels.json. Throws
// InputError naming a bad file.
ClassCounts CountOutputDir(const std::filesystem::path& dir, bool* from_shards = nullptr);

// The table printed by `bevforge stats`, and the two files it writes.
std::string ClassStatsTable(const ClassStats& stats);
std::string ClassStatsJson(const ClassStats& stats, const std::string& source);
// `class_weights: [...]` and `prior: [...]`, as the paper's YAML config.
std::string ClassStatsYaml(const ClassStats& stats);

}  // namespace bev::records
