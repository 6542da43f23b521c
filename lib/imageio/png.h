#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace bev::imageio {

// A decoded greyscale or RGB image, row-major, 8 or 16 bits per sample.
struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;        // 1 grey, 3 RGB
  int bit_depth = 8;       // 8 or 16
  std::vector<std::uint16_t> samples;  // width*height*channels, any depth
};

// Encodes a single-channel 16-bit PNG (the label format the paper's trainer
// reads). Deterministic: fixed zlib level and no timestamp chunk.
std::vector<std::uint8_t> EncodePng16(std::span<const std::uint16_t> pixels, int width,
                                      int height);
// Encodes an 8-bit RGB PNG (figures).
std::vector<std::uint8_t> EncodePngRgb8(std::span<const std::uint8_t> rgb, int width, int height);

// The size a caller expects (0: any). Checked against the header before any
// pixel memory is allocated.
struct PngExpect {
  int width = 0;
  int height = 0;
};

// Decodes any PNG into Image without changing its depth or channels (palette
// and grey+alpha are expanded to RGB/grey). Throws InputError naming `source`,
// also when the header declares another size than `expect`, or more pixel
// bytes than the compressed data could hold (deflate expands at most ~1032:1),
// so a 120-byte file cannot claim 40000 x 40000.
Image DecodePng(std::span<const std::uint8_t> bytes, const std::string& source,
                PngExpect expect = {});
Image ReadPng(const std::filesystem::path& path, PngExpect expect = {});

}  // namespace bev::imageio
