#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

// The one .npy header codec (NumPy's format 1.0 - 3.0) for every reader and
// writer of arrays: Argoverse rasters and SE(2) matrices, label .npy files,
// eval's score arrays. Callers check the dtype and shape they need.
namespace bev {

// The element type: numpy's kind letter ('b' bool, 'u' unsigned, 'i' signed,
// 'f' float) and item size. Only little-endian (or byte-order-free) descrs.
struct NpyDtype {
  char kind = 'u';
  int item_size = 1;
  std::string descr;  // as written, e.g. "|u1", "<f2", "<u8"
};

struct NpyHeader {
  int major_version = 1;
  NpyDtype dtype;
  bool fortran_order = false;
  std::vector<std::size_t> shape;
  std::size_t header_bytes = 0;  // magic to the dict's '\n': where the data starts
  std::size_t num_items() const;
};

// Parses the header strictly: the magic, version 1.0, 2.0 or 3.0, the dict
// numpy writes ({'descr': ..., 'fortran_order': ..., 'shape': (...), } in
// any order, each key once, no other key), a descr of b1, u/i 1/2/4/8 or
// f 2/4/8 in little-endian ('<'), native ('=') or, for one byte, '|' order,
// a shape of non-negative integers whose bytes the file holds (it may hold
// more). Throws InputError naming `source`, record "header" (or "data" for
// a truncated body) and the field.
NpyHeader ParseNpyHeader(std::span<const std::uint8_t> bytes, const std::filesystem::path& source);

// A format 1.0 header in numpy's layout (C order): magic, version, length,
// the dict padded with spaces and a '\n' so the data starts at a multiple
// of 64 bytes (numpy.save writes the same bytes for label-sized shapes; it
// may pad a short dict further).
std::vector<std::uint8_t> EncodeNpyHeader(const std::string& descr, std::span<const std::size_t> shape);

}  // namespace bev
