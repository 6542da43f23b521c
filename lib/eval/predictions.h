#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "records/label_reader.h"

namespace bev::eval {

// Where the predictions of one key are. Predictions are keyed like the labels
// and come as files or tar members named "<key>.<suffix>":
//   <key>.npy            float16/float32 scores, shape [layers, rows, cols]
//                        (labels.json layer order, INVALID excluded, cells in
//                        the label's index order), each in [0, 1]; a uint
//                        .npy of shape [rows, cols] is a binary label (below)
//   <key>.<layer>.png    one 8-bit greyscale PNG per layer (score = value / 255),
//                        <layer> = the layer's name in labels.json
//   <key>.png, <key>.labels.png, <key>.labels.npy
//                        a bit-packed binary label in the label encoding
//                        (score 1 where the layer's bit is set, else 0;
//                        its INVALID bit is ignored)
// A folder of such files, tar shards of such members (<P>/*.tar or
// <P>/shards/*.tar), or a bevforge output itself (<P>/labels.json: its labels
// are read as binary predictions, PNG layout or shards).
struct PredictionLocation {
  std::filesystem::path tar;                 // non-empty: members are in this tar
  std::vector<std::filesystem::path> files;  // else: the key's files
  bool label_file = false;  // files[0] is a bevforge label (any name): a binary label
};

struct PredictionSet {
  std::filesystem::path root;
  std::string description;  // for reports: "directory", "tar shards", "bevforge output (...)"
  std::map<std::string, PredictionLocation> by_key;
};

// Indexes the predictions under `root` (reads tar shards once to list their
// members). Throws InputError naming the file when a name fits no key.
PredictionSet IndexPredictions(const std::filesystem::path& root);

// A key's members as (suffix, bytes).
using PredictionMembers = std::vector<std::pair<std::string, std::vector<std::uint8_t>>>;

// Turns one key's members into score levels [cell][LevelStride] (layer c
// of cell i at i * LevelStride + c; lanes >= layers are left as they were) under `byte_cuts`
// (8-bit PNGs, binary labels) or `float_cuts` (.npy scores); returns which.
// Throws InputError naming the key (and member) on a shape or layer-count
// mismatch, a missing layer PNG, a score outside [0, 1] or NaN.
const ScoreCuts* DecodePredictionLevels(const PredictionMembers& members, const std::string& key,
                                        const std::string& source,
                                        const records::LabelSetSpec& spec,
                                        const ScoreCuts& byte_cuts, const ScoreCuts& float_cuts,
                                        std::vector<std::uint8_t>* levels,
                                        std::vector<std::uint64_t>* scratch);


}  // namespace bev::eval
