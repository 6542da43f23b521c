#include "records/label_npy.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"

namespace bev::records {
namespace {

std::vector<std::uint8_t> Header(const char* descr, const GridSpec& grid) {
  const std::size_t shape[2] = {static_cast<std::size_t>(grid.rows), static_cast<std::size_t>(grid.cols)};
  return EncodeNpyHeader(descr, shape);
}

}  // namespace

std::vector<std::uint8_t> EncodeLabelNpy(const Grid<std::uint64_t>& label, LabelEncoding encoding) {
  const bool wide = encoding == LabelEncoding::kNpyU64;
  std::vector<std::uint8_t> out = Header(wide ? "<u8" : "<u4", label.spec());
  const std::size_t item = wide ? 8 : 4;
  const std::size_t header_size = out.size();
  out.resize(header_size + label.size() * item);
  std::uint8_t* data = out.data() + header_size;
  // Little-endian byte by byte: the layout does not depend on the host.
  for (std::size_t i = 0; i < label.size(); ++i) {
    std::uint64_t v = label.data()[i];
    for (std::size_t b = 0; b < item; ++b, v >>= 8) *data++ = static_cast<std::uint8_t>(v & 0xff);
  }
  return out;
}

Grid<std::uint64_t> DecodeLabelNpy(std::span<const std::uint8_t> bytes, const GridSpec& grid,
                                   int max_bit, const std::filesystem::path& source) {
  const NpyHeader npy = ParseNpyHeader(bytes, source);
  // Exactly what EncodeLabelNpy writes, byte for byte (a fuzz finding: any
  // minor version was taken), so a resumed run keeps only its own files.
  if (npy.major_version != 1) throw InputError(source, "header", "version", "expected .npy format 1.0");
  const std::size_t item = static_cast<std::size_t>(npy.dtype.item_size);
  const bool u64 = npy.dtype.descr == "<u8";
  const std::vector<std::uint8_t> canonical = Header(u64 ? "<u8" : "<u4", grid);
  if ((!u64 && npy.dtype.descr != "<u4") || npy.header_bytes != canonical.size() ||
      !std::equal(canonical.begin(), canonical.end(), bytes.begin()))
    throw InputError(source, "header", "descr/shape",
                     "expected a C-order '<u4' or '<u8' array of shape (" +
                         std::to_string(grid.rows) + ", " + std::to_string(grid.cols) + ")");
  const std::size_t cells = static_cast<std::size_t>(grid.num_cells());
  if (bytes.size() != npy.header_bytes + cells * item)
    throw InputError(source, "data", "", "expected " + std::to_string(cells * item) + " data bytes");
  Grid<std::uint64_t> label(grid, 0);
  const std::uint8_t* data = bytes.data() + npy.header_bytes;
  const std::uint64_t allowed =
      max_bit >= 63 ? ~std::uint64_t{0} : (std::uint64_t{1} << (max_bit + 1)) - 1;
  for (std::size_t i = 0; i < cells; ++i) {
    std::uint64_t v = 0;
    for (std::size_t b = 0; b < item; ++b) v |= std::uint64_t{data[i * item + b]} << (8 * b);
    if (v & ~allowed)
      throw InputError(source, "cell " + std::to_string(i), "value",
                       "has a bit above INVALID (bit " + std::to_string(max_bit) + ")");
    label.data()[i] = v;
  }
  return label;
}

bool IsCompleteLabelNpy(const std::filesystem::path& path, const GridSpec& grid, int max_bit) {
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error)) return false;
  try {
    DecodeLabelNpy(ReadFileBytes(path), grid, max_bit, path);
    return true;
  } catch (const InputError&) {
    return false;
  }
}

}  // namespace bev::records
