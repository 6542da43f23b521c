#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "core/grid.h"
#include "records/labels_json.h"

namespace bev::records {

// Labels of more layers than a 16-bit PNG holds, as NumPy .npy (format 1.0):
// dtype '<u4' (kNpyU32) or '<u8' (kNpyU64), shape (rows, cols), C order; cell
// value = sum of 2^bit over set layers, as in the PNG. numpy.load, torch
// (via numpy) and webdataset's .npy decoder read it as it is.
std::vector<std::uint8_t> EncodeLabelNpy(const Grid<std::uint64_t>& label, LabelEncoding encoding);

// Decodes what EncodeLabelNpy wrote; throws InputError naming `source` when
// the bytes are not a C-order '<u4'/'<u8' .npy of the grid's size, or a cell
// has a bit above `max_bit`.
Grid<std::uint64_t> DecodeLabelNpy(std::span<const std::uint8_t> bytes, const GridSpec& grid,
                                   int max_bit, const std::filesystem::path& source);

// True when `path` holds a complete label .npy of the grid's size.
bool IsCompleteLabelNpy(const std::filesystem::path& path, const GridSpec& grid, int max_bit);

}  // namespace bev::records
