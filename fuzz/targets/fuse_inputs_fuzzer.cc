// `bevforge fuse`'s readers (fusemap/label_inputs.h, fusemap/prediction_inputs.h):
// the labels of a bevforge output's shards with each sample's pose from its
// <key>.json, decoded as RunFuse decodes them, and predictions as
// PredictionReader reads them (a folder of files, tar shards, or a bevforge
// output itself).
//
// Input: byte 0 picks the output's labels.json (fuzz/data/fuse/<name>/: a v1
// camera output with 16-bit PNG labels, a v2 ego view with PNG labels, a v2
// lidar view of 16 layers with .npy labels, all from the synthetic
// generator); byte 1 the mode; the rest is the file:
//   mode % 4 == 0: the output's shard tar (<out>/shards/s.tar, with a
//                  manifest listing the tar's keys), read by ReadLabelInputs
//                  with the selection bits 2-4 of byte 1 (scene, scene list,
//                  location); every label it returns is decoded (DecodeLabel)
//                  and scored by a PredictionReader over the same output
//   mode % 4 == 1: a tar of predictions (<pred>/shards/p.tar), every key scored
//   mode % 4 >= 2: one prediction file <pred>/k.<suffix>, the suffix picked by
//                  bits 2-4 of byte 1 (npy, png, labels.png, labels.npy,
//                  <layer 0>.png), scored; all but the per-layer PNG also by
//                  eval's reader, which must agree (verdict and scores)
// Checks on what is accepted: a label input has labels.json's grid, a pose
// whose label plane maps onto the ground and a key of the manifest, in time
// order; scores are one per cell and layer, each in [0, 1].
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "eval/predictions.h"
#include "fusemap/label_inputs.h"
#include "fusemap/prediction_inputs.h"
#include "fuzz_support.h"
#include "records/label_reader.h"
#include "records/shard_manifest.h"
#include "records/tar_shards.h"

namespace {

namespace fs = std::filesystem;

[[noreturn]] void Finding(const char* what) {
  std::fprintf(stderr, "FINDING: %s\n", what);
  std::abort();
}

constexpr const char* kOutputs[] = {"camera-v1-png", "ego-v2-png", "lidar-v2-npy"};
constexpr int kNumOutputs = 3;

struct Output {
  fs::path dir;  // the scratch output: labels.json, shards/
  bev::records::LabelSetSpec spec;
};

const Output& OutputFor(int index) {
  static const std::vector<Output> outputs = [] {
    std::vector<Output> made;
    for (const char* name : kOutputs) {
      const fs::path source = fs::path(BEV_FUZZ_DATA_DIR) / "fuse" / name / "labels.json";
      Output out;
      out.dir = bev::fuzz::ScratchDir() / name;
      fs::create_directories(out.dir / "shards");
      fs::copy_file(source, out.dir / "labels.json", fs::copy_options::overwrite_existing);
      out.spec = bev::records::ReadLabelSetSpec(out.dir / "labels.json");
      made.push_back(std::move(out));
    }
    return made;
  }();
  return outputs[index];
}

std::vector<int> AllLayers(const bev::records::LabelSetSpec& spec) {
  std::vector<int> bits;
  for (int b = 0; b < spec.num_layers(); ++b) bits.push_back(b);
  return bits;
}

void CheckScores(const std::vector<float>& scores, const bev::records::LabelSetSpec& spec, std::size_t layers) {
  if (scores.size() != spec.num_cells() * layers) Finding("scores are not one per cell and layer");
  for (float s : scores)
    if (!(s >= 0.0f && s <= 1.0f)) Finding("a score outside [0, 1]");
}

// Every key PredictionReader can be asked for, and the scores it gives
// (those of key `wanted`, when it has them, in `wanted_scores`).
void ScoreEveryKey(const fs::path& root, const bev::records::LabelSetSpec& spec, const std::vector<int>& bits,
                   const std::string& wanted = "", std::vector<float>* wanted_scores = nullptr) {
  std::vector<std::string> keys;
  if (!bev::fuzz::ExpectOnlyInputErrors([&] {
        for (const auto& [key, where] : bev::eval::IndexPredictions(root).by_key) keys.push_back(key);
      }))
    return;
  bev::fuzz::ExpectOnlyInputErrors([&] {
    bev::fusemap::PredictionReader reader(root, spec);
    std::vector<float> scores;
    for (std::size_t i = 0; i < keys.size() && i < 8; ++i)
      if (bev::fuzz::ExpectOnlyInputErrors([&] { reader.Scores(keys[i], bits, &scores); })) {
        CheckScores(scores, spec, bits.size());
        if (bev::fuzz::Tracing()) std::fprintf(stderr, "prediction %s: %zu scores\n", keys[i].c_str(), scores.size());
        if (wanted_scores && keys[i] == wanted) *wanted_scores = scores;
      }
  });
}

// Returns the keys it lists.
std::set<std::string> WriteManifest(const Output& out, const fs::path& tar, std::uint64_t tar_size) {
  // The tar's keys (one placeholder when it does not read), so that
  // ReadLabelInputs looks for each of them in it.
  std::vector<std::string> keys;
  bev::fuzz::ExpectOnlyInputErrors([&] {
    for (const bev::records::ShardSample& s : bev::records::GroupTarSamples(tar, bev::records::ReadTar(tar)))
      if (keys.size() < 64) keys.push_back(s.key);
  });
  if (keys.empty()) keys.push_back("k");
  bev::records::ShardManifest m;
  m.dataset = out.spec.dataset;
  m.dataset_version = out.spec.dataset_version;
  m.semantics = out.spec.semantics;
  m.tool_version = "0.1.0";
  m.split = "all";
  m.partition_rule = "round-robin over group names sorted bytewise";
  m.num_groups_total = 2;
  m.groups = {{"scene-0001", 0}, {"scene-0002", 1}};
  m.shards = {{tar.filename().string(), keys.size(), tar_size, std::string(32, '0')}};
  for (std::size_t i = 0; i < keys.size(); ++i) m.samples.push_back({keys[i], 0, i % 2});
  m.expected_samples = keys.size();
  const std::string text = bev::records::ShardManifestJson(m);
  bev::fuzz::WriteBytes(out.dir / "shards" / "manifest.json",
                        {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  return {keys.begin(), keys.end()};
}

void FuzzLabels(const Output& out, std::uint8_t mode, const std::uint8_t* data, std::size_t size) {
  const fs::path tar = out.dir / "shards" / "s.tar";
  bev::fuzz::WriteBytes(tar, {data, size});
  const std::set<std::string> manifest_keys = WriteManifest(out, tar, size);
  bev::fusemap::LabelSelection selection;
  if (mode & 0x04) selection.scene = "scene-0001";
  if (mode & 0x08) selection.scenes = {"scene-0001", "scene-0002"};
  if (mode & 0x10) selection.location = "boston-seaport";
  std::vector<bev::fusemap::LabelInput> inputs;
  if (!bev::fuzz::ExpectOnlyInputErrors(
          [&] { inputs = bev::fusemap::ReadLabelInputs(out.dir, out.spec, selection); })) {
    if (bev::fuzz::Tracing()) std::fprintf(stderr, "ReadLabelInputs refused (%zu keys)\n", manifest_keys.size());
    return;
  }
  if (bev::fuzz::Tracing()) std::fprintf(stderr, "ReadLabelInputs: %zu labels\n", inputs.size());
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const bev::fusemap::LabelInput& in = inputs[i];
    const bev::fuse::LabelFootprint& f = in.footprint;
    if (f.rows != out.spec.rows || f.cols != out.spec.cols || f.resolution_m != out.spec.resolution_m)
      Finding("a label input without labels.json's grid");
    if (!(std::abs(f.world_from_label.linear.determinant()) >= 1e-6) || !f.world_from_label.translation.allFinite())
      Finding("a label input whose pose does not map onto the ground");
    if (!manifest_keys.count(in.key)) Finding("a label input the manifest does not list");
    if (i > 0 && (inputs[i - 1].timestamp > in.timestamp ||
                  (inputs[i - 1].timestamp == in.timestamp && inputs[i - 1].key >= in.key)))
      Finding("label inputs out of time order");
  }
  // As RunFuse uses them: each label decoded, and scored when the output
  // itself is the prediction source (`fuse --pred <the same output>`).
  std::vector<std::uint64_t> cells;
  const std::vector<int> bits = AllLayers(out.spec);
  for (std::size_t i = 0; i < inputs.size() && i < 8; ++i) {
    const bool decoded = bev::fuzz::ExpectOnlyInputErrors(
        [&] { bev::records::DecodeLabel(inputs[i].label_bytes, out.spec, inputs[i].key, &cells); });
    if (decoded && cells.size() != out.spec.num_cells()) Finding("DecodeLabel gave another cell count");
    if (bev::fuzz::Tracing()) std::fprintf(stderr, "label %s: decoded %d\n", inputs[i].key.c_str(), decoded);
  }
  bev::fuzz::ExpectOnlyInputErrors([&] {
    bev::fusemap::PredictionReader reader(out.dir, out.spec);
    std::vector<float> scores;
    for (std::size_t i = 0; i < inputs.size() && i < 8; ++i)
      if (bev::fuzz::ExpectOnlyInputErrors([&] { reader.Scores(inputs[i].key, bits, &scores); })) {
        CheckScores(scores, out.spec, bits.size());
        if (bev::fuzz::Tracing()) std::fprintf(stderr, "scored %s: %zu scores\n", inputs[i].key.c_str(), scores.size());
      }
  });
}

// eval's reader (DecodePredictionLevels) on one member; `fused`: fuse's
// scores of every layer (cell-major), empty where fuse refused it.
void CompareWithEval(const bev::records::LabelSetSpec& spec, const std::string& suffix,
                     std::span<const std::uint8_t> bytes, const std::vector<float>& fused) {
  static const bev::eval::ScoreCuts byte_cuts = bev::eval::ByteScoreCuts(0.5);
  static const bev::eval::ScoreCuts float_cuts = bev::eval::FloatScoreCuts(0.5);
  const bev::eval::PredictionMembers members = {{suffix, {bytes.begin(), bytes.end()}}};
  std::vector<std::uint8_t> levels;
  std::vector<std::uint64_t> scratch;
  const bev::eval::ScoreCuts* cuts = nullptr;
  const bool eval_ok = bev::fuzz::ExpectOnlyInputErrors([&] {
    cuts = bev::eval::DecodePredictionLevels(members, "k", "pred", spec, byte_cuts, float_cuts, &levels, &scratch);
  });
  if (bev::fuzz::Tracing()) std::fprintf(stderr, "eval reads k.%s: %d, fuse: %d\n", suffix.c_str(), eval_ok, !fused.empty());
  if (eval_ok != !fused.empty()) Finding("fuse and eval disagree on whether a prediction file is one");
  if (!eval_ok) return;
  const std::size_t layers = static_cast<std::size_t>(spec.num_layers());
  const std::size_t stride = bev::eval::LevelStride(spec.num_layers());
  for (std::size_t i = 0; i < spec.num_cells(); ++i)
    for (std::size_t k = 0; k < layers; ++k) {
      const float score = fused[i * layers + k];
      const std::uint8_t want = cuts == &byte_cuts ? (score == 1.0f ? 255 : score == 0.0f ? 0 : 1)
                                                   : bev::eval::FloatLevel(float_cuts, score);
      if (levels[i * stride + k] != want) Finding("fuse's scores and eval's levels differ");
    }
}

void FuzzPredictions(const Output& out, std::uint8_t mode, const std::uint8_t* data, std::size_t size) {
  static const fs::path root = [] {
    const fs::path dir = bev::fuzz::ScratchDir() / "pred";
    fs::create_directories(dir / "shards");
    return dir;
  }();
  // Only this input's file in the folder.
  for (const fs::path& dir : {root, root / "shards"})
    for (const auto& entry : fs::directory_iterator(dir))
      if (entry.is_regular_file()) fs::remove(entry.path());
  std::vector<int> bits = AllLayers(out.spec);
  if (mode % 4 == 1) {
    bev::fuzz::WriteBytes(root / "shards" / "p.tar", {data, size});
  } else {
    const std::string suffixes[] = {"npy", "png", "labels.png", "labels.npy", out.spec.layer_names[0] + ".png"};
    const std::size_t pick = (mode >> 2) % 5;
    if (pick == 4) bits = {0};  // one PNG per layer: only layer 0's is there
    bev::fuzz::WriteBytes(root / ("k." + suffixes[pick]), {data, size});
    if (pick < 4) {
      // fuse reads predictions as `bevforge eval` does: the same verdict on
      // a file of scores or a binary label, the same scores (eval's levels).
      std::vector<float> fused;
      ScoreEveryKey(root, out.spec, bits, "k", &fused);
      CompareWithEval(out.spec, suffixes[pick], {data, size}, fused);
      return;
    }
  }
  ScoreEveryKey(root, out.spec, bits);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const Output& out = OutputFor(data[0] % kNumOutputs);
  const std::uint8_t mode = data[1];
  if (mode % 4 == 0) FuzzLabels(out, mode, data + 2, size - 2);
  else FuzzPredictions(out, mode, data + 2, size - 2);
  return 0;
}
