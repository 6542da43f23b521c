#include "eval/predictions.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "imageio/png.h"
#include "records/tar_shards.h"

namespace bev::eval {
namespace {

void AddFile(PredictionSet* set, const std::string& key, const std::filesystem::path& path) {
  PredictionLocation& location = set->by_key[key];
  if (!location.tar.empty())
    throw InputError(path, key, "key", "also in tar " + location.tar.string());
  location.files.push_back(path);
}

void IndexTar(PredictionSet* set, const std::filesystem::path& tar) {
  for (const records::ShardSample& sample : records::GroupTarSamples(tar, records::ReadTar(tar))) {
    PredictionLocation& location = set->by_key[sample.key];
    if (!location.files.empty() || (!location.tar.empty() && location.tar != tar))
      throw InputError(tar, sample.key, "key",
                       "this key's predictions are also in " +
                           (location.tar.empty() ? location.files[0] : location.tar).string());
    location.tar = tar;
  }
}

bool IsBinaryLabelSuffix(const std::string& suffix) {
  return suffix == "png" || suffix == "labels.png" || suffix == "labels.npy";
}

void CheckLevelsSize(const std::string& key, const std::string& member, std::size_t got,
                     std::size_t expected, const std::string& what) {
  if (got != expected)
    throw InputError(member, key, "shape", what);
}

// Binary label -> levels 0 / 255 per layer.
void BinaryLevels(const std::vector<std::uint64_t>& words, const records::LabelSetSpec& spec,
                  std::vector<std::uint8_t>* levels) {
  const std::size_t cells = spec.num_cells();
  const std::size_t stride = LevelStride(spec.num_layers());
  levels->resize(cells * stride);
  for (std::size_t i = 0; i < cells; ++i)
    for (int c = 0; c < spec.num_layers(); ++c)
      (*levels)[i * stride + c] = ((words[i] >> c) & 1u) ? 255 : 0;
}

}  // namespace

PredictionSet IndexPredictions(const std::filesystem::path& root) {
  PredictionSet set;
  set.root = root;
  if (!std::filesystem::is_directory(root)) throw InputError(root, "not a directory");
  if (std::filesystem::exists(root / "labels.json")) {
    const records::LabelSetSpec spec = records::ReadLabelSetSpec(root / "labels.json");
    const records::LabelListing listing = records::ListLabels(root, spec);
    set.description = std::string("bevforge output (binary labels, ") +
                      (listing.from_shards ? "shards" : "PNG layout") + ")";
    for (const records::LabelLocation& label : listing.labels) {
      if (listing.from_shards) set.by_key[label.key].tar = label.file;
      else set.by_key[label.key] = {{}, {label.file}, true};
    }
    return set;
  }
  std::vector<std::filesystem::path> files, tars;
  for (const auto& dir : {root, root / "shards"}) {
    if (!std::filesystem::is_directory(dir)) continue;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (!entry.is_regular_file() || IsAtomicTempName(entry.path())) continue;
      if (entry.path().filename().string().starts_with(".")) continue;
      if (entry.path().extension() == ".tar") tars.push_back(entry.path());
      else if (dir == root) files.push_back(entry.path());
    }
  }
  // Sorted: which file an error names must not depend on the file system.
  std::sort(files.begin(), files.end());
  std::sort(tars.begin(), tars.end());
  for (const auto& path : files) {
    const std::string name = path.filename().string();
    const std::string ext = path.extension().string();
    if (ext != ".npy" && ext != ".png") continue;  // notes, READMEs, ...
    const std::size_t dot = name.find('.');
    AddFile(&set, name.substr(0, dot), path);
  }
  for (const auto& tar : tars) IndexTar(&set, tar);
  set.description = tars.empty() ? "directory" : files.empty() ? "tar shards" : "directory and tar shards";
  return set;
}

const ScoreCuts* DecodePredictionLevels(const PredictionMembers& members, const std::string& key,
                                        const std::string& source,
                                        const records::LabelSetSpec& spec,
                                        const ScoreCuts& byte_cuts, const ScoreCuts& float_cuts,
                                        std::vector<std::uint8_t>* levels,
                                        std::vector<std::uint64_t>* scratch) {
  const std::size_t cells = spec.num_cells();
  const int layers = spec.num_layers();
  const std::size_t stride = LevelStride(layers);
  const std::string where = source + ": key " + key;
  // One form per key: scores .npy, a binary label, or one PNG per layer.
  const std::pair<std::string, std::vector<std::uint8_t>>* npy = nullptr;
  const std::pair<std::string, std::vector<std::uint8_t>>* binary = nullptr;
  std::vector<const std::vector<std::uint8_t>*> layer_pngs(layers, nullptr);
  int layer_png_count = 0;
  for (const auto& member : members) {
    const std::string& suffix = member.first;
    if (suffix == "npy" || suffix == "pred.npy") {
      npy = &member;
    } else if (IsBinaryLabelSuffix(suffix)) {
      binary = &member;
    } else if (suffix.ends_with(".png")) {
      const std::string layer = suffix.substr(0, suffix.size() - 4);
      const auto it = std::find(spec.layer_names.begin(), spec.layer_names.end(), layer);
      if (it == spec.layer_names.end())
        throw InputError(where, key, suffix, "no layer named '" + layer + "' in labels.json");
      layer_pngs[it - spec.layer_names.begin()] = &member.second;
      ++layer_png_count;
    }
  }
  const int forms = (npy != nullptr) + (binary != nullptr) + (layer_png_count > 0);
  if (forms == 0) throw InputError(where, key, "predictions", "no prediction file for this key");
  if (forms > 1)
    throw InputError(where, key, "predictions", "more than one of .npy, binary label and per-layer PNGs");

  if (npy) {
    const std::string member = where + "." + npy->first;
    const NpyHeader header = ParseNpyHeader(npy->second, member);
    if (header.dtype.kind == 'u') {
      // A uint .npy is a binary label in the npy encoding.
      records::DecodeLabel(npy->second, spec, member, scratch);
      BinaryLevels(*scratch, spec, levels);
      return &byte_cuts;
    }
    const std::size_t item_bytes = static_cast<std::size_t>(header.dtype.item_size);
    if (header.dtype.kind != 'f' || (item_bytes != 2 && item_bytes != 4))
      throw InputError(where + ".npy", key, "dtype", "expected float16 or float32 scores, got " + header.dtype.descr);
    if (header.fortran_order)
      throw InputError(member, "npy header", "fortran_order", "only C order is supported");
    if (npy->second.size() - header.header_bytes != header.num_items() * item_bytes)
      throw InputError(member, "npy header", "shape",
                       "data size " + std::to_string(npy->second.size() - header.header_bytes) +
                           " bytes does not match the shape");
    if (header.shape.size() != 3 || header.shape[0] != static_cast<std::size_t>(layers) ||
        header.shape[1] != static_cast<std::size_t>(spec.rows) ||
        header.shape[2] != static_cast<std::size_t>(spec.cols)) {
      std::string got;
      for (std::size_t d : header.shape) got += (got.empty() ? "" : ", ") + std::to_string(d);
      throw InputError(where + ".npy", key, "shape",
                       "expected (" + std::to_string(layers) + ", " + std::to_string(spec.rows) +
                           ", " + std::to_string(spec.cols) + ") = [layers, rows, cols], got (" +
                           got + ")");
    }
    levels->resize(cells * stride);
    const std::uint8_t* data = npy->second.data() + header.header_bytes;
    // Cell by cell, all layers: the writes are sequential, the reads are
    // `layers` sequential streams.
    for (std::size_t i = 0; i < cells; ++i) {
      std::uint8_t* out = levels->data() + i * stride;
      for (int c = 0; c < layers; ++c) {
        const std::size_t at = static_cast<std::size_t>(c) * cells + i;
        float score;
        if (item_bytes == 2) {
          // float16: one table look-up gives the level (or says it is no score).
          std::uint16_t half;
          std::memcpy(&half, data + 2 * at, 2);
          const std::uint8_t level = float_cuts.half_level[half];
          if (level != kNotAScore) {
            out[c] = level;
            continue;
          }
          score = HalfToFloat(half);
        } else {
          std::memcpy(&score, data + 4 * at, 4);
        }
        if (!(score >= 0.0f && score <= 1.0f))
          throw InputError(where + ".npy", key, "value",
                           "score " + std::to_string(score) + " at layer " + spec.layer_names[c] +
                               ", cell " + std::to_string(i) + " is outside [0, 1] or NaN");
        out[c] = FastFloatLevel(float_cuts, score);
      }
    }
    return &float_cuts;
  }
  if (binary) {
    records::DecodeLabel(binary->second, spec, where + "." + binary->first, scratch);
    BinaryLevels(*scratch, spec, levels);
    return &byte_cuts;
  }
  levels->resize(cells * stride);
  // Plain greyscale PNGs (what PIL, OpenCV and libpng write) are inflated
  // here and unfiltered 16 layers at a time straight into the cell-major
  // levels; any other PNG goes through DecodePng, layer by layer in order,
  // so the first bad layer is the one named.
  thread_local std::vector<std::vector<std::uint8_t>> filtered;
  thread_local std::vector<std::uint8_t> blank;  // filter 0, residual 0: a plane of zeros
  if (filtered.size() < static_cast<std::size_t>(layers)) filtered.resize(layers);
  std::vector<imageio::Image> decoded(layers);
  std::vector<bool> inflated(layers, false);
  for (int c = 0; c < layers; ++c) {
    if (!layer_pngs[c])
      throw InputError(where, key, spec.layer_names[c] + ".png", "no PNG for this layer");
    if (imageio::InflatePlainGreyPng(*layer_pngs[c], spec.cols, spec.rows, 8, &filtered[c])) {
      inflated[c] = true;
      continue;
    }
    const std::string member = where + "." + spec.layer_names[c] + ".png";
    imageio::Image image = imageio::DecodePng(*layer_pngs[c], member);
    if (image.channels != 1 || image.bit_depth != 8)
      throw InputError(member, key, "png", "expected an 8-bit greyscale PNG");
    CheckLevelsSize(key, member, image.samples.size(), cells,
                    "expected " + std::to_string(spec.cols) + "x" + std::to_string(spec.rows) +
                        ", got " + std::to_string(image.width) + "x" + std::to_string(image.height));
    if (image.width != spec.cols)
      throw InputError(member, key, "shape", "expected width " + std::to_string(spec.cols));
    decoded[c] = std::move(image);
  }
  if (blank.size() < cells + spec.rows + 16) blank.assign(cells + spec.rows + 16, 0);
  for (int group = 0; group < layers; group += 16) {
    std::vector<const std::uint8_t*> planes;
    for (int c = group; c < std::min(layers, group + 16); ++c)
      planes.push_back(inflated[c] ? filtered[c].data() : blank.data());
    imageio::UnfilterGrey8Interleaved(planes, spec.cols, spec.rows, levels->data() + group, stride);
  }
  for (int c = 0; c < layers; ++c) {
    if (inflated[c]) continue;
    std::uint8_t* out = levels->data() + c;
    for (std::size_t i = 0; i < cells; ++i) out[i * stride] = static_cast<std::uint8_t>(decoded[c].samples[i]);
  }
  return &byte_cuts;
}

}  // namespace bev::eval
