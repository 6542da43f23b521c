#pragma once

#include <cstdint>
#include <vector>

#include "core/check.h"

namespace bev::viewer {

struct Rgb {
  std::uint8_t r = 0;
  std::uint8_t g = 0;
  std::uint8_t b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// An 8-bit RGB picture, row-major, pixel (x, y) at rgb[3 * (y * width + x)];
// x grows to the right, y downwards (image convention, row 0 at the top).
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;

  RgbImage() = default;
  RgbImage(int width_px, int height_px, Rgb fill)
      : width(width_px), height(height_px), rgb(static_cast<std::size_t>(width_px) * height_px * 3) {
    for (std::size_t i = 0; i < rgb.size(); i += 3) {
      rgb[i] = fill.r;
      rgb[i + 1] = fill.g;
      rgb[i + 2] = fill.b;
    }
  }
  Rgb at(int x, int y) const {
    BEV_CHECK(x >= 0 && x < width && y >= 0 && y < height);
    const std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
    return {p[0], p[1], p[2]};
  }
  void set(int x, int y, Rgb c) {
    BEV_CHECK(x >= 0 && x < width && y >= 0 && y < height);
    std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * width + x) * 3];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }
};

}  // namespace bev::viewer
