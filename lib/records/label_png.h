#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "core/grid.h"

namespace bev::records {

// The per-sample layout the paper's trainer reads: one single-channel 16-bit PNG
// per camera image, `width = cols`, `height = rows`, row 0 nearest the camera,
// value = sum of 2^bit over set layers.
std::vector<std::uint8_t> EncodeLabelPng(const LabelBits& label);

// Writes `label` to `path` atomically (temp name + rename).
void WriteLabelPng(const std::filesystem::path& path, const LabelBits& label);
// The same for a label already encoded by EncodeLabelPng.
void WriteEncodedLabelPng(const std::filesystem::path& path, std::span<const std::uint8_t> png);

// True when `path` holds a complete, decodable label PNG of the grid's size:
// what a resumed run trusts instead of recomputing.
bool IsCompleteLabelPng(const std::filesystem::path& path, const GridSpec& grid);

// Decodes a label PNG; throws InputError naming the file when it is not a
// 16-bit single-channel PNG of the expected size (`grid` given) or any size.
LabelBits ReadLabelPng(const std::filesystem::path& path, const GridSpec& grid);

}  // namespace bev::records
