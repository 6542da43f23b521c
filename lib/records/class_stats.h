#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/grid.h"

namespace bev::records {

// Per-class cell counts over VISIBLE cells only (INVALID bit clear), the
// population the paper's loss is computed on.
struct ClassCounts {
  std::vector<std::string> class_names;  // bit order
  std::vector<std::uint64_t> positive;   // visible cells with the class bit set
  std::uint64_t visible_cells = 0;
  std::uint64_t total_cells = 0;
  std::size_t labels = 0;
};

// Adds one label; bit `class_names.size()` is INVALID.
void AddLabel(const LabelBits& label, ClassCounts* counts);

// What the paper's config takes: prior = frequency = positive / visible, and
// class weight = sqrt(1 / frequency). A class with no positive cell has
// frequency 0 and weight 0 (it contributes no positive term; marked absent).
struct ClassStats {
  ClassCounts counts;
  std::vector<double> frequency;
  std::vector<double> weight;
};
ClassStats ComputeClassStats(const ClassCounts& counts);

// Counts every label of an output dir: from its shards when
// <dir>/shards/manifest.json exists (`from_shards` says which), else from every
// *.png under <dir> outside hidden folders and shards/. Classes and grid come
// from <dir>/labels.json. Throws InputError naming a bad file.
ClassCounts CountOutputDir(const std::filesystem::path& dir, bool* from_shards = nullptr);

// The table printed by `bevforge stats`, and the two files it writes.
std::string ClassStatsTable(const ClassStats& stats);
std::string ClassStatsJson(const ClassStats& stats, const std::string& source);
// `class_weights: [...]` and `prior: [...]`, as the paper's YAML config.
std::string ClassStatsYaml(const ClassStats& stats);

}  // namespace bev::records
