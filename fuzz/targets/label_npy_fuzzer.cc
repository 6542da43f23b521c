// Label .npy files (labels of more than 15 layers): the generator's strict
// decoder and resume check (records/label_npy.h) and eval's reader
// (records/label_reader.h DecodeLabel), which must agree on what they accept.
#include <cstdlib>

#include "fuzz_support.h"
#include "records/label_npy.h"
#include "records/label_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // The first byte picks the layer count (so the INVALID bit) of the spec.
  const int layers = 15 + data[0] % 49;  // 15 .. 63
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  const bev::GridSpec grid{.x_min_m = 0, .z_min_m = 0, .resolution_m = 0.5, .rows = 4, .cols = 3};
  bev::Grid<std::uint64_t> strict(grid, 0);
  const bool strict_ok = bev::fuzz::ExpectOnlyInputErrors(
      [&] { strict = bev::records::DecodeLabelNpy(bytes, grid, layers, "label.npy"); });
  if (strict_ok) {
    // The strict decoder takes exactly the bytes its encoder writes.
    const bool wide = bytes.size() == bev::records::EncodeLabelNpy(strict, bev::records::LabelEncoding::kNpyU64).size();
    const std::vector<std::uint8_t> again = bev::records::EncodeLabelNpy(
        strict, wide ? bev::records::LabelEncoding::kNpyU64 : bev::records::LabelEncoding::kNpyU32);
    if (again.size() != bytes.size() || !std::equal(again.begin(), again.end(), bytes.begin()))
      std::abort();
  }
  bev::records::LabelSetSpec spec;
  spec.format_version = 2;
  spec.rows = grid.rows;
  spec.cols = grid.cols;
  spec.resolution_m = grid.resolution_m;
  for (int k = 0; k < layers; ++k) spec.layer_names.push_back("l" + std::to_string(k));
  spec.invalid_bit = layers;
  spec.file_kind = bev::records::LabelFileKind::kNpy;
  spec.word_bytes = layers + 1 <= 32 ? 4 : 8;
  std::vector<std::uint64_t> cells;
  const bool reader_ok = bev::fuzz::ExpectOnlyInputErrors(
      [&] { bev::records::DecodeLabel(bytes, spec, "label.npy", &cells); });
  // Whatever the generator writes, eval reads, cell for cell.
  if (strict_ok) {
    if (!reader_ok) std::abort();
    for (std::size_t i = 0; i < cells.size(); ++i)
      if (cells[i] != strict.data()[i]) std::abort();
  }
  const std::filesystem::path path = bev::fuzz::InputAsFile(bytes.data(), bytes.size(), "label.npy");
  if (bev::records::IsCompleteLabelNpy(path, grid, layers) != strict_ok) std::abort();
  return 0;
}
