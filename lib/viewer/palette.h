#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <span>

#include "viewer/rgb_image.h"

namespace bev::viewer {

// The fixed class palette, by class index (bit), the same for every dataset so a
// figure reads the same everywhere. The first 16 entries are the paper-sized
// sets' colours; entries 16..63 (layer sets beyond a 16-bit label) are spread
// around the hue circle by the golden angle (hue 0.11 + 0.618 k, k = index -
// 16) at saturation 1.0 / 0.7 (k even / odd) and value 0.45 / 0.65 / 0.85
// (k mod 3 = 0 / 1 / 2), each channel rounded from 255 * [0, 1]. All 64 are distinct, and none is white (visible, no class), black
// (INVALID) or a marker colour (render_test checks).
inline constexpr int kPaletteSize = 64;
inline constexpr std::array<Rgb, 16> kClassPalette = {{
    {150, 150, 150},  // 0 drivable_area: grey
    {227, 119, 194},  // 1
    {188, 189, 34},   // 2
    {23, 190, 207},   // 3
    {31, 119, 180},   // 4
    {255, 127, 14},   // 5
    {44, 160, 44},    // 6
    {214, 39, 40},    // 7
    {148, 103, 189},  // 8
    {140, 86, 75},    // 9
    {255, 187, 120},  // 10
    {152, 223, 138},  // 11
    {255, 152, 150},  // 12
    {197, 176, 213},  // 13
    {158, 218, 229},  // 14
    {219, 219, 141},  // 15
}};
inline constexpr Rgb kInvalidColor{0, 0, 0};        // INVALID cells
inline constexpr Rgb kEmptyColor{255, 255, 255};    // visible, no class
inline constexpr Rgb kBackgroundColor{232, 232, 232};  // figure background
inline constexpr Rgb kTextColor{20, 20, 20};
inline constexpr Rgb kCameraMarkerColor{220, 0, 0};   // camera marker, ego car
inline constexpr Rgb kFrustumColor{255, 0, 255};      // camera fields of view on ego views

namespace detail {
inline Rgb HsvToRgb(double h, double s, double v) {
  const double c = v * s;
  const double hp = h * 6.0;
  const double x = c * (1.0 - std::abs(std::fmod(hp, 2.0) - 1.0));
  double r = 0, g = 0, b = 0;
  if (hp < 1) r = c, g = x;
  else if (hp < 2) r = x, g = c;
  else if (hp < 3) g = c, b = x;
  else if (hp < 4) g = x, b = c;
  else if (hp < 5) r = x, b = c;
  else r = c, b = x;
  const double m = v - c;
  auto to8 = [m](double value) { return static_cast<std::uint8_t>(std::lround(255.0 * (value + m))); };
  return {to8(r), to8(g), to8(b)};
}
}  // namespace detail

inline const std::array<Rgb, kPaletteSize>& ClassPalette() {
  static const std::array<Rgb, kPaletteSize> palette = [] {
    std::array<Rgb, kPaletteSize> p{};
    for (int i = 0; i < 16; ++i) p[i] = kClassPalette[i];
    for (int i = 16; i < kPaletteSize; ++i) {
      const int k = i - 16;
      const double hue = std::fmod(0.11 + k * 0.6180339887498949, 1.0);
      // Darker and more saturated than the first 16 (light, Tableau-like), so a
      // layer beyond 16 does not pass for one of them.
      const double saturation = (k % 2 == 0) ? 1.0 : 0.7;
      const double value = (k % 3 == 0) ? 0.45 : (k % 3 == 1) ? 0.65 : 0.85;
      p[i] = detail::HsvToRgb(hue, saturation, value);
    }
    return p;
  }();
  return palette;
}

inline Rgb ClassColor(int class_index) {
  return ClassPalette()[static_cast<std::size_t>(class_index) % kPaletteSize];
}

// The class a composite view paints for `bits`: the highest class index set
// among the first `num_classes` bits (the paper's figures draw objects over
// map layers that way), or -1 when none is set.
inline int TopClass(std::uint64_t bits, int num_classes) {
  for (int c = num_classes - 1; c >= 0; --c)
    if (bits & (std::uint64_t{1} << c)) return c;
  return -1;
}

// The same with an explicit stacking order, bottom first (`order` lists class
// indices; the last one set wins), or -1 when none is set.
inline int TopClassInOrder(std::uint64_t bits, std::span<const int> order) {
  for (auto it = order.rbegin(); it != order.rend(); ++it)
    if (bits & (std::uint64_t{1} << *it)) return *it;
  return -1;
}

}  // namespace bev::viewer
