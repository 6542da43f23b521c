#include "fusemap/label_inputs.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "core/input_error.h"
#include "records/shard_manifest.h"
#include "records/tar_shards.h"

namespace bev::fusemap {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const json& Field(const json& record, const char* name, const fs::path& tar, const std::string& key) {
  const auto it = record.find(name);
  if (it == record.end()) throw InputError(tar, key + ".json", name, "missing");
  return *it;
}

// The 4x4 row-major matrix `name`: every entry a finite number.
std::array<std::array<double, 4>, 4> Matrix4(const json& record, const char* name, const fs::path& tar,
                                             const std::string& key) {
  const json& m = Field(record, name, tar, key);
  std::array<std::array<double, 4>, 4> out{};
  if (!m.is_array() || m.size() != 4) throw InputError(tar, key + ".json", name, "expected a 4x4 matrix");
  for (int r = 0; r < 4; ++r) {
    if (!m[r].is_array() || m[r].size() != 4)
      throw InputError(tar, key + ".json", name, "expected a 4x4 matrix");
    for (int c = 0; c < 4; ++c) {
      if (!m[r][c].is_number() || !std::isfinite(m[r][c].get<double>()))
        throw InputError(tar, key + ".json", name, "expected finite numbers");
      out[r][c] = m[r][c].get<double>();
    }
  }
  return out;
}

std::string StringField(const json& record, const char* name, const fs::path& tar,
                        const std::string& key, bool required) {
  const auto it = record.find(name);
  if (it == record.end()) {
    if (required) throw InputError(tar, key + ".json", name, "missing");
    return "";
  }
  if (!it->is_string()) throw InputError(tar, key + ".json", name, "expected a string");
  return it->get<std::string>();
}

// The sample's grid must be labels.json's: the label bytes are decoded by it.
void CheckShape(const json& record, const records::LabelSetSpec& spec, const fs::path& tar,
                const std::string& key) {
  const bool camera = spec.frame == "camera";
  const json& g = Field(record, camera ? "grid" : "view", tar, key);
  const char* rows = camera ? "rows" : "nx";
  const char* cols = camera ? "cols" : "ny";
  const char* row_min = camera ? "z_min_m" : "x_min_m";
  const char* col_min = camera ? "x_min_m" : "y_min_m";
  const auto number = [&](const char* name) {
    const auto it = g.find(name);
    if (it == g.end() || !it->is_number())
      throw InputError(tar, key + ".json", std::string(camera ? "grid." : "view.") + name, "missing or not a number");
    return it->get<double>();
  };
  if (number(rows) != spec.rows || number(cols) != spec.cols ||
      std::abs(number(row_min) - spec.row_min_m) > 1e-9 || std::abs(number(col_min) - spec.col_min_m) > 1e-9 ||
      std::abs(number("resolution_m") - spec.resolution_m) > 1e-12)
    throw InputError(tar, key + ".json", camera ? "grid" : "view", "differs from labels.json's");
}

}  // namespace

std::vector<LabelInput> ReadLabelInputs(const fs::path& labels_dir, const records::LabelSetSpec& spec,
                                        const LabelSelection& selection) {
  const records::LabelListing listing = records::ListLabels(labels_dir, spec);
  if (!listing.from_shards)
    throw InputError(labels_dir / "labels.json",
                     "fuse needs each label's pose, which only the shards record (<key>.json): "
                     "generate with --format shards or png,shards");
  const std::set<std::string> scenes(selection.scenes.begin(), selection.scenes.end());
  const auto selected_group = [&](const std::string& group) {
    if (!selection.scene.empty() && group != selection.scene) return false;
    return scenes.empty() || scenes.count(group) > 0;
  };
  // Which keys of which tar, so each tar is read once.
  std::map<fs::path, std::set<std::string>> keys_by_tar;
  for (const records::LabelLocation& label : listing.labels)
    if (selected_group(label.group)) keys_by_tar[label.file].insert(label.key);

  const std::string label_member = "labels." + spec.file_extension();
  const bool camera = spec.frame == "camera";
  std::vector<LabelInput> inputs;
  for (const auto& [tar, keys] : keys_by_tar) {
    for (records::ShardSample& sample : records::GroupTarSamples(tar, records::ReadTar(tar))) {
      if (!keys.count(sample.key)) continue;
      const records::ShardMember* json_member = nullptr;
      records::ShardMember* label = nullptr;
      for (records::ShardMember& m : sample.members) {
        if (m.suffix == "json") json_member = &m;
        if (m.suffix == label_member) label = &m;
      }
      if (!json_member) throw InputError(tar, sample.key, "json", "the sample has no <key>.json");
      if (!label) throw InputError(tar, sample.key, label_member, "the sample has no label");
      const json record = json::parse(json_member->bytes.begin(), json_member->bytes.end(), nullptr, false);
      if (!record.is_object()) throw InputError(tar, sample.key + ".json", "", "not a JSON object");
      LabelInput in;
      in.key = sample.key;
      in.source = tar.string();
      in.group = StringField(record, "group", tar, sample.key, true);
      in.location = StringField(record, "location", tar, sample.key, false);
      in.sample_token = StringField(record, "sample_token", tar, sample.key, true);
      const json& ts = Field(record, "timestamp", tar, sample.key);
      if (!ts.is_number_integer()) throw InputError(tar, sample.key + ".json", "timestamp", "expected an integer");
      in.timestamp = ts.get<std::int64_t>();
      if (!selection.location.empty() && !in.location.empty() && in.location != selection.location) continue;
      CheckShape(record, spec, tar, sample.key);
      const auto ego = Matrix4(record, "world_from_ego", tar, sample.key);
      in.ego_x_m = ego[0][3];
      in.ego_y_m = ego[1][3];
      fuse::LabelFootprint& f = in.footprint;
      f.rows = spec.rows;
      f.cols = spec.cols;
      f.row_min_m = spec.row_min_m;
      f.col_min_m = spec.col_min_m;
      f.resolution_m = spec.resolution_m;
      if (camera) {
        // Label rows run along camera depth z, columns along camera x: the
        // camera BEV plane (x, z) -> world of geom::WorldFromBevAffine, with
        // its two coordinates swapped.
        const auto m = Matrix4(record, "world_from_camera", tar, sample.key);
        f.world_from_label.linear << m[0][2], m[0][0], m[1][2], m[1][0];
        f.world_from_label.translation << m[0][3], m[1][3];
      } else {
        const auto m = Matrix4(record, "world_from_view", tar, sample.key);
        f.world_from_label.linear << m[0][0], m[0][1], m[1][0], m[1][1];
        f.world_from_label.translation << m[0][3], m[1][3];
      }
      if (std::abs(f.world_from_label.linear.determinant()) < 1e-6)
        throw InputError(tar, sample.key + ".json", camera ? "world_from_camera" : "world_from_view",
                         "the label plane does not map onto the ground (degenerate pose)");
      in.label_bytes = std::move(label->bytes);
      inputs.push_back(std::move(in));
    }
  }
  std::sort(inputs.begin(), inputs.end(), [](const LabelInput& a, const LabelInput& b) {
    return a.timestamp != b.timestamp ? a.timestamp < b.timestamp : a.key < b.key;
  });
  return inputs;
}

}  // namespace bev::fusemap
