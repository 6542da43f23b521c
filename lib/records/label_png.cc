#include "records/label_png.h"

#include "core/files.h"
#include "core/input_error.h"
#include "imageio/png.h"

namespace bev::records {

std::vector<std::uint8_t> EncodeLabelPng(const LabelBits& label) {
  return imageio::EncodePng16({label.data(), label.size()}, label.spec().cols, label.spec().rows);
}

void WriteLabelPng(const std::filesystem::path& path, const LabelBits& label) {
  WriteEncodedLabelPng(path, EncodeLabelPng(label));
}

void WriteEncodedLabelPng(const std::filesystem::path& path, std::span<const std::uint8_t> png) {
  // A resumed run decodes every label before trusting it, so a power loss
  // cannot make it keep a bad one: no fdatasync per label.
  WriteFileAtomic(path, png, Durability::kProcessCrashSafe);
}

LabelBits ReadLabelPng(const std::filesystem::path& path, const GridSpec& grid) {
  // The grid's size is checked against the header before decoding.
  const imageio::Image image = imageio::ReadPng(path, {grid.cols, grid.rows});
  if (image.channels != 1 || image.bit_depth != 16)
    throw InputError(path, "not a bevforge label: expected a 16-bit single-channel PNG, found " +
                               std::to_string(image.bit_depth) + "-bit with " +
                               std::to_string(image.channels) + " channel(s)");
  if (image.width != grid.cols || image.height != grid.rows)
    throw InputError(path, "label is " + std::to_string(image.width) + "x" +
                               std::to_string(image.height) + ", expected " +
                               std::to_string(grid.cols) + "x" + std::to_string(grid.rows));
  LabelBits label(grid);
  std::copy(image.samples.begin(), image.samples.end(), label.data());
  return label;
}

bool IsCompleteLabelPng(const std::filesystem::path& path, const GridSpec& grid) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) return false;
  try {
    ReadLabelPng(path, grid);
    return true;
  } catch (const InputError&) {
    return false;
  }
}

}  // namespace bev::records
