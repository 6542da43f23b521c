#pragma once

#include <cstddef>

#include "drawing/drawing.h"
#include "viewer/rgb_image.h"

// The viewer's figures as OpenCV draws them (drawing/drawing.h): the bytes
// stay RGB, so a colour's channels are read as r, g, b. For the viewer's own
// sources only (drawing is a private dependency of the module).
namespace bev::viewer {

inline drawing::Canvas CanvasOf(RgbImage* image) {
  return {image->rgb.data(), image->height, image->width, 3, static_cast<std::size_t>(image->width) * 3};
}
// A read-only view: the canvas type has no const form, the data is not written.
inline drawing::Canvas CanvasOf(const RgbImage& image) { return CanvasOf(const_cast<RgbImage*>(&image)); }

inline drawing::Colour ColourOf(Rgb c) {
  return {static_cast<double>(c.r), static_cast<double>(c.g), static_cast<double>(c.b)};
}

}  // namespace bev::viewer
