#include "fusemap/prediction_inputs.h"

#include "core/npy.h"

#include <cmath>
#include <cstring>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "eval/metrics.h"
#include "imageio/png.h"
#include "records/tar_shards.h"

namespace bev::fusemap {

namespace fs = std::filesystem;

PredictionReader::PredictionReader(const fs::path& root, const records::LabelSetSpec& spec)
    : set_(eval::IndexPredictions(root)), spec_(spec) {}

PredictionReader::Members PredictionReader::MembersOf(const std::string& key) {
  const auto it = set_.by_key.find(key);
  if (it == set_.by_key.end())
    throw InputError(set_.root, key, "", "no prediction for this label (fuse needs one for every label)");
  const eval::PredictionLocation& where = it->second;
  Members members;
  if (!where.tar.empty()) {
    if (where.tar != cached_tar_) {
      cached_members_.clear();
      for (records::ShardSample& sample : records::GroupTarSamples(where.tar, records::ReadTar(where.tar)))
        for (records::ShardMember& m : sample.members)
          cached_members_[sample.key].emplace_back(m.suffix, std::move(m.bytes));
      cached_tar_ = where.tar;
    }
    return cached_members_[key];
  }
  for (const fs::path& file : where.files) {
    const std::string name = file.filename().string();
    // A bevforge label is a binary prediction whatever its name.
    const std::string suffix = where.label_file ? "labels." + spec_.file_extension()
                               : name.size() > key.size() + 1 ? name.substr(key.size() + 1) : name;
    members.emplace_back(suffix, ReadFileBytes(file));
  }
  return members;
}

void PredictionReader::Scores(const std::string& key, std::span<const int> layer_bits, std::vector<float>* out) {
  const Members members = MembersOf(key);
  const std::size_t cells = spec_.num_cells();
  const std::size_t layers = layer_bits.size();
  out->assign(cells * layers, 0.0f);
  const std::string where = (set_.root / key).string();
  for (const auto& [suffix, bytes] : members) {
    if (suffix == "npy") {
      const NpyHeader h = ParseNpyHeader(bytes, where + ".npy");
      // float16 / float32 in either little-endian spelling ('<' or '='), the
      // data exactly the shape's: what `bevforge eval` takes (eval/predictions.cc).
      const std::size_t item_bytes = static_cast<std::size_t>(h.dtype.item_size);
      if (h.dtype.kind == 'f' && (item_bytes == 2 || item_bytes == 4)) {
        if (h.fortran_order) throw InputError(where + ".npy", key, "fortran_order", "expected C order");
        if (bytes.size() - h.header_bytes != h.num_items() * item_bytes)
          throw InputError(where + ".npy", key, "shape",
                           "data size " + std::to_string(bytes.size() - h.header_bytes) +
                               " bytes does not match the shape");
        if (h.shape.size() != 3 || h.shape[0] != static_cast<std::size_t>(spec_.num_layers()) ||
            h.shape[1] != static_cast<std::size_t>(spec_.rows) || h.shape[2] != static_cast<std::size_t>(spec_.cols))
          throw InputError(where + ".npy", key, "shape",
                           "expected [" + std::to_string(spec_.num_layers()) + ", " + std::to_string(spec_.rows) +
                               ", " + std::to_string(spec_.cols) + "] (layers of labels.json, rows, cols)");
        const std::uint8_t* data = bytes.data() + h.header_bytes;
        for (std::size_t k = 0; k < layers; ++k)
          for (std::size_t c = 0; c < cells; ++c) {
            const std::size_t at = static_cast<std::size_t>(layer_bits[k]) * cells + c;
            float v;
            if (item_bytes == 4) {
              std::memcpy(&v, data + 4 * at, 4);
            } else {
              std::uint16_t half;
              std::memcpy(&half, data + 2 * at, 2);
              v = eval::HalfToFloat(half);
            }
            if (!(v >= 0.0f && v <= 1.0f))
              throw InputError(where + ".npy", key, "scores", "a score outside [0, 1] or NaN");
            (*out)[c * layers + k] = v;
          }
        return;
      }
    }
    if (suffix == "png" || suffix == "labels.png" || suffix == "labels.npy" || suffix == "npy") {
      records::DecodeLabel(bytes, spec_, where + "." + suffix, &bits_);
      for (std::size_t c = 0; c < cells; ++c)
        for (std::size_t k = 0; k < layers; ++k) (*out)[c * layers + k] = (bits_[c] >> layer_bits[k]) & 1 ? 1.0f : 0.0f;
      return;
    }
  }
  // One 8-bit PNG per layer.
  for (std::size_t k = 0; k < layers; ++k) {
    const std::string want = spec_.layer_names[layer_bits[k]] + ".png";
    const std::vector<std::uint8_t>* png = nullptr;
    for (const auto& [suffix, bytes] : members)
      if (suffix == want) png = &bytes;
    if (!png) throw InputError(where + "." + want, key, want, "no prediction of this layer");
    const imageio::Image image = imageio::DecodePng(*png, where + "." + want, {spec_.cols, spec_.rows});
    if (image.channels != 1 || image.bit_depth != 8)
      throw InputError(where + "." + want, key, want, "expected an 8-bit greyscale PNG");
    for (std::size_t c = 0; c < cells; ++c) (*out)[c * layers + k] = image.samples[c] / 255.0f;
  }
}

}  // namespace bev::fusemap
