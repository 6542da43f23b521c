// libbevforge_opencv.so: the only code that calls OpenCV (drawing/drawing.h
// says why it is a module). Each function is the OpenCV call of its name; it
// links OpenCV and nothing of bevforge's static libraries.
#include <opencv2/imgproc.hpp>

#include "drawing/drawing.h"

namespace bev::drawing {
namespace {

static_assert(kLine8 == cv::LINE_8 && kLineAntialiased == cv::LINE_AA && kFilled == cv::FILLED &&
              kFontHersheySimplex == cv::FONT_HERSHEY_SIMPLEX);
static_assert(sizeof(Point) == sizeof(cv::Point) && alignof(Point) == alignof(cv::Point));

cv::Mat MatOf(const Canvas& c) { return cv::Mat(c.rows, c.cols, CV_8UC(c.channels), c.data, c.step); }
cv::Point ToCv(Point p) { return {p.x, p.y}; }
cv::Scalar ToCv(Colour c) { return cv::Scalar(c.c0, c.c1, c.c2); }
// Point and cv::Point are both two ints, x then y.
const cv::Point* ToCv(const Point* points) { return reinterpret_cast<const cv::Point*>(points); }
const cv::Point** ToCv(const Point* const* rings) {
  return const_cast<const cv::Point**>(reinterpret_cast<const cv::Point* const*>(rings));
}

void Line(const Canvas& canvas, Point a, Point b, Colour colour, int thickness, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::line(mat, ToCv(a), ToCv(b), ToCv(colour), thickness, line_type);
}
void Circle(const Canvas& canvas, Point centre, int radius, Colour colour, int thickness, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::circle(mat, ToCv(centre), radius, ToCv(colour), thickness, line_type);
}
void Rectangle(const Canvas& canvas, Point corner, Point opposite, Colour colour, int thickness, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::rectangle(mat, ToCv(corner), ToCv(opposite), ToCv(colour), thickness, line_type);
}
void FillConvexPoly(const Canvas& canvas, const Point* points, int count, Colour colour, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::fillConvexPoly(mat, ToCv(points), count, ToCv(colour), line_type);
}
void FillPoly(const Canvas& canvas, const Point* const* rings, const int* counts, int num_rings, Colour colour,
              int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::fillPoly(mat, ToCv(rings), counts, num_rings, ToCv(colour), line_type);
}
void Polylines(const Canvas& canvas, const Point* const* rings, const int* counts, int num_rings, bool closed,
               Colour colour, int thickness, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::polylines(mat, ToCv(rings), counts, num_rings, closed, ToCv(colour), thickness, line_type);
}
void PutText(const Canvas& canvas, const char* text, Point origin, int font, double scale, Colour colour,
             int thickness, int line_type) {
  cv::Mat mat = MatOf(canvas);
  cv::putText(mat, text, ToCv(origin), font, scale, ToCv(colour), thickness, line_type);
}
Size TextSize(const char* text, int font, double scale, int thickness, int* baseline) {
  const cv::Size size = cv::getTextSize(text, font, scale, thickness, baseline);
  return {size.width, size.height};
}
void ResizeArea(const Canvas& src, const Canvas& dst) {
  cv::Mat out = MatOf(dst);  // preallocated: resize writes into it
  cv::resize(MatOf(src), out, out.size(), 0, 0, cv::INTER_AREA);
}
void Rotate90Counterclockwise(const Canvas& src, const Canvas& dst) {
  cv::Mat out = MatOf(dst);  // preallocated, src.cols x src.rows
  cv::rotate(MatOf(src), out, cv::ROTATE_90_COUNTERCLOCKWISE);
}

const OpenCvApi kApi{Line,     Circle,  Rectangle, FillConvexPoly, FillPoly, Polylines, PutText,
                     TextSize, ResizeArea, Rotate90Counterclockwise};

}  // namespace
}  // namespace bev::drawing

// The module's one entry point (drawing/drawing.h, kEntrySymbol).
extern "C" __attribute__((visibility("default"))) void* bevforge_opencv_api(int interface_version) {
  if (interface_version != bev::drawing::kInterfaceVersion) return nullptr;
  return const_cast<bev::drawing::OpenCvApi*>(&bev::drawing::kApi);
}
