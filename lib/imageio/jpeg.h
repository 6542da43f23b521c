#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace bev::imageio {

// Encodes an 8-bit RGB image as a baseline JPEG (libjpeg-turbo). Deterministic.
std::vector<std::uint8_t> EncodeJpegRgb(std::span<const std::uint8_t> rgb, int width, int height,
                                        int quality = 85);

struct JpegInfo {
  int width = 0;
  int height = 0;
  int components = 0;
};
// Reads the JPEG header only; throws InputError naming `source` if it is not a JPEG.
JpegInfo ReadJpegInfo(std::span<const std::uint8_t> bytes, const std::string& source);
// Fully decodes to RGB (for viewers and round-trip tests).
std::vector<std::uint8_t> DecodeJpegRgb(std::span<const std::uint8_t> bytes,
                                        const std::string& source, JpegInfo* info);

}  // namespace bev::imageio
