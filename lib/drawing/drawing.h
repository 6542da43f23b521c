#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

// OpenCV's drawing, loaded when first needed. libopencv_core and _imgproc
// bring a dozen libraries (LAPACK, BLAS, gfortran, X11, GLX, ...) whose
// loading took 7-11 ms of every bevforge start on this machine, half of it,
// while only the reference protocols' fills (--compat roddick, --compat
// bevfusion), the viewer's figures and eval's plots draw with it. So the
// OpenCV calls live in a module, libbevforge_opencv.so (drawing/module/),
// that OpenCv() dlopens on first use, and nothing else links OpenCV.
//
// The module is a thin adaptor: each function is the OpenCV call of the same
// name on the same arguments, so what is drawn is OpenCV's, pixel for pixel.
// Module and binary come from one build; a module from another is refused by
// kInterfaceVersion.
namespace bev::drawing {

// cv::Point, cv::Size, and the first three values of a cv::Scalar (a colour
// in the image's channel order).
struct Point {
  int x = 0, y = 0;
};
struct Size {
  int width = 0, height = 0;
};
struct Colour {
  double c0 = 0, c1 = 0, c2 = 0;
};

// An image OpenCV draws into: `rows` rows of `step` bytes, each `cols` pixels
// of `channels` (1 or 3) 8-bit values, as cv::Mat(rows, cols, CV_8UC(channels),
// data, step). Not owned.
struct Canvas {
  std::uint8_t* data = nullptr;
  int rows = 0, cols = 0, channels = 1;
  std::size_t step = 0;
  // The sub-image at (x, y) of width x height pixels, as cv::Mat(canvas, Rect).
  Canvas Region(int x, int y, int width, int height) const {
    return {data + static_cast<std::size_t>(y) * step + static_cast<std::size_t>(x) * channels, height, width,
            channels, step};
  }
};

// OpenCV's constants of the same names.
inline constexpr int kLine8 = 8;
inline constexpr int kLineAntialiased = 16;  // cv::LINE_AA
inline constexpr int kFilled = -1;
inline constexpr int kFontHersheySimplex = 0;

// The module's functions: OpenCV's, on Canvas (drawing/module/opencv_module.cc).
struct OpenCvApi {
  void (*line)(const Canvas&, Point, Point, Colour, int thickness, int line_type);
  void (*circle)(const Canvas&, Point centre, int radius, Colour, int thickness, int line_type);
  void (*rectangle)(const Canvas&, Point corner, Point opposite, Colour, int thickness, int line_type);
  void (*fill_convex_poly)(const Canvas&, const Point* points, int count, Colour, int line_type);
  // rings[i] holds counts[i] points.
  void (*fill_poly)(const Canvas&, const Point* const* rings, const int* counts, int num_rings, Colour,
                    int line_type);
  void (*polylines)(const Canvas&, const Point* const* rings, const int* counts, int num_rings, bool closed,
                    Colour, int thickness, int line_type);
  void (*put_text)(const Canvas&, const char* text, Point origin, int font, double scale, Colour, int thickness,
                   int line_type);
  Size (*text_size)(const char* text, int font, double scale, int thickness, int* baseline);
  // cv::resize(src, dst, dst.size(), 0, 0, INTER_AREA).
  void (*resize_area)(const Canvas& src, const Canvas& dst);
  // cv::rotate(src, dst, ROTATE_90_COUNTERCLOCKWISE): dst is src.cols x src.rows.
  void (*rotate_90_counterclockwise)(const Canvas& src, const Canvas& dst);
};

// The module's file name, and the environment variable that, when set, names
// the one file to load instead of searching.
inline constexpr const char* kModuleFileName = "libbevforge_opencv.so";
inline constexpr const char* kModuleEnvVar = "BEV_OPENCV_MODULE";
// Bumped whenever this header changes in a way the module must match.
inline constexpr int kInterfaceVersion = 1;
// The one symbol the module exports: extern "C" void* bevforge_opencv_api(int
// interface_version), its OpenCvApi, nullptr when the versions differ.
inline constexpr const char* kEntrySymbol = "bevforge_opencv_api";

// Loads the module on the first call (thread-safe; core/loadable_module.h
// says where it looks). Throws std::runtime_error naming the files tried, an
// installation problem; a later call tries again.
const OpenCvApi& OpenCv();

// The calls with OpenCV's default arguments.
inline void Line(const Canvas& canvas, Point a, Point b, Colour colour, int thickness = 1, int line_type = kLine8) {
  OpenCv().line(canvas, a, b, colour, thickness, line_type);
}
inline void Circle(const Canvas& canvas, Point centre, int radius, Colour colour, int thickness = 1,
                   int line_type = kLine8) {
  OpenCv().circle(canvas, centre, radius, colour, thickness, line_type);
}
inline void Rectangle(const Canvas& canvas, Point corner, Point opposite, Colour colour, int thickness = 1,
                      int line_type = kLine8) {
  OpenCv().rectangle(canvas, corner, opposite, colour, thickness, line_type);
}
// cv::rectangle(img, cv::Rect(x, y, width, height), ...): nothing for an
// empty rectangle, else the corners (x, y) and (x + width - 1, y + height - 1).
inline void Rectangle(const Canvas& canvas, int x, int y, int width, int height, Colour colour, int thickness = 1,
                      int line_type = kLine8) {
  if (width <= 0 || height <= 0) return;
  OpenCv().rectangle(canvas, {x, y}, {x + width - 1, y + height - 1}, colour, thickness, line_type);
}
inline void FillConvexPoly(const Canvas& canvas, const Point* points, int count, Colour colour,
                           int line_type = kLine8) {
  OpenCv().fill_convex_poly(canvas, points, count, colour, line_type);
}
void FillPoly(const Canvas& canvas, const std::vector<std::vector<Point>>& rings, Colour colour,
              int line_type = kLine8);
void Polylines(const Canvas& canvas, const std::vector<std::vector<Point>>& rings, bool closed, Colour colour,
               int thickness = 1, int line_type = kLine8);
inline void PutText(const Canvas& canvas, const std::string& text, Point origin, int font, double scale,
                    Colour colour, int thickness = 1, int line_type = kLine8) {
  OpenCv().put_text(canvas, text.c_str(), origin, font, scale, colour, thickness, line_type);
}
inline Size TextSize(const std::string& text, int font, double scale, int thickness, int* baseline) {
  return OpenCv().text_size(text.c_str(), font, scale, thickness, baseline);
}

}  // namespace bev::drawing
