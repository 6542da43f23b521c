#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "eval/predictions.h"
#include "records/label_reader.h"

namespace bev::fusemap {

// Predictions as `bevforge eval` reads them (eval/predictions.h: a folder,
// tar shards or a bevforge output; per key a float16/float32 .npy
// [layers, rows, cols], one 8-bit PNG per layer, or a binary label), turned
// into probabilities for fusion.
class PredictionReader {
 public:
  PredictionReader(const std::filesystem::path& root, const records::LabelSetSpec& spec);

  // Key's scores of the layers `layer_bits` (labels.json indices), as
  // out[cell * layer_bits.size() + k], cells in the label's C order. Throws
  // InputError naming the key (and member) when it has no prediction, a
  // shape or layer count that does not fit labels.json, or a score outside
  // [0, 1] or NaN.
  void Scores(const std::string& key, std::span<const int> layer_bits, std::vector<float>* out);

 private:
  using Members = std::vector<std::pair<std::string, std::vector<std::uint8_t>>>;
  Members MembersOf(const std::string& key);
  eval::PredictionSet set_;
  records::LabelSetSpec spec_;
  // The members of the tar read last, by key (labels come in time order,
  // which mostly walks a shard at a time).
  std::filesystem::path cached_tar_;
  std::map<std::string, Members> cached_members_;
  std::vector<std::uint64_t> bits_;
};

}  // namespace bev::fusemap
