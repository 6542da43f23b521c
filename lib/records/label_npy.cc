#include "records/label_npy.h"

#include <cstring>
#include <string>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::records {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr std::size_t kMagicSize = 6;

std::string Header(const char* descr, const GridSpec& grid) {
  std::string dict = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" +
                     std::to_string(grid.rows) + ", " + std::to_string(grid.cols) + "), }";
  // numpy pads the header with spaces and a newline so the data starts at a
  // multiple of 64 bytes.
  const std::size_t preamble = kMagicSize + 2 + 2;
  const std::size_t total = (preamble + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - preamble - dict.size() - 1, ' ');
  dict += '\n';
  return dict;
}

}  // namespace

std::vector<std::uint8_t> EncodeLabelNpy(const Grid<std::uint64_t>& label, LabelEncoding encoding) {
  const bool wide = encoding == LabelEncoding::kNpyU64;
  const std::string header = Header(wide ? "<u8" : "<u4", label.spec());
  const std::size_t item = wide ? 8 : 4;
  std::vector<std::uint8_t> out(kMagicSize + 4 + header.size() + label.size() * item);
  std::memcpy(out.data(), kMagic, kMagicSize);
  out[6] = 1;  // format version 1.0
  out[7] = 0;
  out[8] = static_cast<std::uint8_t>(header.size() & 0xff);
  out[9] = static_cast<std::uint8_t>(header.size() >> 8);
  std::memcpy(out.data() + 10, header.data(), header.size());
  std::uint8_t* data = out.data() + 10 + header.size();
  // Little-endian byte by byte: the layout does not depend on the host.
  for (std::size_t i = 0; i < label.size(); ++i) {
    std::uint64_t v = label.data()[i];
    for (std::size_t b = 0; b < item; ++b, v >>= 8) *data++ = static_cast<std::uint8_t>(v & 0xff);
  }
  return out;
}

Grid<std::uint64_t> DecodeLabelNpy(std::span<const std::uint8_t> bytes, const GridSpec& grid,
                                   int max_bit, const std::filesystem::path& source) {
  if (bytes.size() < 10 || std::memcmp(bytes.data(), kMagic, kMagicSize) != 0)
    throw InputError(source, "header", "magic", "not a .npy file");
  // Exactly 1.0, what EncodeLabelNpy writes (a fuzz finding: any minor
  // version was taken).
  if (bytes[6] != 1 || bytes[7] != 0)
    throw InputError(source, "header", "version", "expected .npy format 1.0");
  const std::size_t header_size = bytes[8] | (std::size_t{bytes[9]} << 8);
  if (10 + header_size > bytes.size()) throw InputError(source, "header", "", "truncated header");
  const std::string header(reinterpret_cast<const char*>(bytes.data()) + 10, header_size);
  std::size_t item = 0;
  if (header == Header("<u4", grid))
    item = 4;
  else if (header == Header("<u8", grid))
    item = 8;
  else
    throw InputError(source, "header", "descr/shape",
                     "expected a C-order '<u4' or '<u8' array of shape (" +
                         std::to_string(grid.rows) + ", " + std::to_string(grid.cols) + ")");
  const std::size_t cells = static_cast<std::size_t>(grid.num_cells());
  if (bytes.size() != 10 + header_size + cells * item)
    throw InputError(source, "data", "", "expected " + std::to_string(cells * item) + " data bytes");
  Grid<std::uint64_t> label(grid, 0);
  const std::uint8_t* data = bytes.data() + 10 + header_size;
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
