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
// Encodes an 8-bit greyscale PNG with libpng's adaptive row filters (what
// PIL and OpenCV write for a score map; benchmarks and tests of readers).
std::vector<std::uint8_t> EncodePngGrey8(std::span<const std::uint8_t> grey, int width, int height);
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

// The fast path under DecodePng, for callers that unfilter themselves. Takes
// only a plain greyscale PNG: IHDR (`bit_depth` 8 or 16, not interlaced,
// `width` x `height`), IDAT..., IEND and no other chunk, every CRC right, a
// zlib stream that inflates (libdeflate) to exactly the image data with a
// right Adler-32, and every row's filter type in 0..4. Writes the filtered
// image data (per row a filter byte, then the row's bytes) to `filtered`,
// followed by 16 bytes of slack, and returns true. Returns false for anything
// else, which DecodePng (libpng) then decodes, or refuses naming the problem.
bool InflatePlainGreyPng(std::span<const std::uint8_t> bytes, int width, int height, int bit_depth,
                         std::vector<std::uint8_t>* filtered);

// Unfilters up to 16 8-bit images of one size at once, one per vector lane
// (PNG filters 0..4; the Paeth recurrence runs along a row, so one image
// cannot use the lanes): `filtered[k]` as InflatePlainGreyPng wrote it, pixel
// (x, y) of image k to out[(y * width + x) * stride + k]; lanes k >=
// filtered.size() of each 16 are set to 0. stride >= 16.
void UnfilterGrey8Interleaved(std::span<const std::uint8_t* const> filtered, int width, int height,
                              std::uint8_t* out, std::size_t stride);

}  // namespace bev::imageio
