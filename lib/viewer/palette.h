#pragma once

#include <array>
#include <cstdint>

#include "viewer/rgb_image.h"

namespace bev::viewer {

// The fixed class palette, by class index (bit), the same for every dataset so a
// figure reads the same everywhere. 16 entries cover every 16-bit label; none is
// white (visible, no class) or black (INVALID).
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
inline constexpr Rgb kCameraMarkerColor{220, 0, 0};

inline Rgb ClassColor(int class_index) {
  return kClassPalette[static_cast<std::size_t>(class_index) % kClassPalette.size()];
}

// The class a composite view paints for `bits`: the highest class index set
// among the first `num_classes` bits (the paper's figures draw objects over
// map layers that way), or -1 when none is set.
inline int TopClass(std::uint16_t bits, int num_classes) {
  for (int c = num_classes - 1; c >= 0; --c)
    if (bits & (1u << c)) return c;
  return -1;
}

}  // namespace bev::viewer
