#include "viewer/fused_map_figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>
#include <opencv2/imgproc.hpp>

#include "viewer/palette.h"

namespace bev::viewer {

namespace {

constexpr int kMargin = 12;
constexpr int kTitle = 28;
constexpr int kLegendWidth = 200;
constexpr int kRow = 16;
constexpr int kSwatch = 12;
constexpr int kBelow = 34;  // scale bar

cv::Scalar ToScalar(Rgb c) { return cv::Scalar(c.r, c.g, c.b); }

void Text(cv::Mat& mat, const std::string& text, int x, int y, double scale) {
  cv::putText(mat, text, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale, ToScalar(kTextColor), 1,
              cv::LINE_AA);
}

// A round scale-bar length near a fifth of the panel.
double ScaleBarMetres(double panel_m) {
  const double target = panel_m / 5;
  double step = std::pow(10.0, std::floor(std::log10(std::max(target, 1e-3))));
  for (double m : {5.0, 2.0, 1.0})
    if (step * m <= target) return step * m;
  return step;
}

}  // namespace

RgbImage RenderFusedMapFigure(const FusedMapPicture& p) {
  const int scale = std::max(1, 600 / std::max(1, std::max(p.width, p.height)));
  const int panel_w = p.width * scale, panel_h = p.height * scale;
  const int layers = static_cast<int>(p.probability.size());
  const int legend_rows = layers + 3;
  const int width = kMargin + panel_w + kMargin + kLegendWidth + kMargin;
  const int height = kTitle + std::max(panel_h + kBelow, legend_rows * kRow) + kMargin;
  RgbImage figure(width, height, kBackgroundColor);
  const int x0 = kMargin, y0 = kTitle;
  for (int r = 0; r < p.height; ++r)
    for (int c = 0; c < p.width; ++c) {
      const std::size_t at = static_cast<std::size_t>(r) * p.width + c;
      Rgb colour = kInvalidColor;
      if (p.count[at] > 0) {
        colour = kEmptyColor;
        for (int k = 0; k < layers; ++k)
          if (p.probability[k][at] > 0.5f) colour = ClassColor(p.layer_bits[k]);
      }
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) {
          std::uint8_t* px =
              &figure.rgb[(static_cast<std::size_t>(y0 + r * scale + dy) * width + x0 + c * scale + dx) * 3];
          px[0] = colour.r;
          px[1] = colour.g;
          px[2] = colour.b;
        }
    }
  cv::Mat mat(figure.height, figure.width, CV_8UC3, figure.rgb.data());
  if (!p.trajectory_px.empty()) {
    std::vector<cv::Point> points;
    for (const auto& [x, y] : p.trajectory_px)
      points.emplace_back(x0 + static_cast<int>(std::lround(x * scale)),
                          y0 + static_cast<int>(std::lround(y * scale)));
    cv::Rect clip(x0, y0, panel_w, panel_h);
    cv::Mat panel = mat(clip);
    for (cv::Point& pt : points) pt -= cv::Point(x0, y0);
    cv::polylines(panel, points, false, ToScalar(kCameraMarkerColor), 2, cv::LINE_AA);
    cv::circle(panel, points.front(), 5, ToScalar(kCameraMarkerColor), 2, cv::LINE_AA);
  }
  Text(mat, p.title, kMargin, 19, 0.5);
  // Scale bar.
  const double bar_m = ScaleBarMetres(p.width * p.resolution_m);
  const int bar_px = static_cast<int>(std::lround(bar_m / p.resolution_m * scale));
  const int bar_y = y0 + panel_h + 18;
  cv::line(mat, {x0, bar_y}, {x0 + bar_px, bar_y}, ToScalar(kTextColor), 2);
  char label[32];
  std::snprintf(label, sizeof label, "%g m", bar_m);
  Text(mat, label, x0 + bar_px + 6, bar_y + 4, 0.4);
  // Legend: layers in order, then unobserved, observed without a layer, trajectory.
  const int lx = x0 + panel_w + kMargin;
  for (int j = 0; j < legend_rows; ++j) {
    const int y = y0 + j * kRow;
    Rgb colour;
    std::string name;
    if (j < layers) {
      colour = ClassColor(p.layer_bits[j]);
      name = p.layer_names[j] + " > 0.5";
    } else if (j == layers) {
      colour = kInvalidColor;
      name = "never observed";
    } else if (j == layers + 1) {
      colour = kEmptyColor;
      name = "observed, no layer";
    } else {
      colour = kCameraMarkerColor;
      name = "ego trajectory (o: start)";
    }
    cv::rectangle(mat, cv::Rect(lx - 1, y - 1, kSwatch + 2, kSwatch + 2), ToScalar({110, 110, 110}), 1);
    cv::rectangle(mat, cv::Rect(lx, y, kSwatch, kSwatch), ToScalar(colour), cv::FILLED);
    Text(mat, name, lx + kSwatch + 6, y + 10, 0.38);
  }
  return figure;
}

RgbImage RenderOverlapFigure(const OverlapPicture& p) {
  static constexpr Rgb kTrain{31, 119, 180}, kVal{255, 127, 14}, kBoth{214, 39, 40};
  const int scale = std::max(1, 600 / std::max(1, std::max(p.width, p.height)));
  const int panel_w = p.width * scale, panel_h = p.height * scale;
  const int width = kMargin + panel_w + kMargin + kLegendWidth + kMargin;
  const int height = kTitle + std::max(panel_h + kBelow, 4 * kRow) + kMargin;
  RgbImage figure(std::max(width, 760), height, kBackgroundColor);
  const int x0 = kMargin, y0 = kTitle;
  for (int r = 0; r < p.height; ++r)
    for (int c = 0; c < p.width; ++c) {
      const std::uint8_t s = p.cells[static_cast<std::size_t>(r) * p.width + c];
      const Rgb colour = s == 3 ? kBoth : s == 2 ? kVal : s == 1 ? kTrain : kEmptyColor;
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) {
          std::uint8_t* px =
              &figure.rgb[(static_cast<std::size_t>(y0 + r * scale + dy) * figure.width + x0 + c * scale + dx) * 3];
          px[0] = colour.r;
          px[1] = colour.g;
          px[2] = colour.b;
        }
    }
  cv::Mat mat(figure.height, figure.width, CV_8UC3, figure.rgb.data());
  Text(mat, p.title, kMargin, 19, 0.45);
  const double bar_m = ScaleBarMetres(p.width * p.resolution_m);
  const int bar_px = static_cast<int>(std::lround(bar_m / p.resolution_m * scale));
  const int bar_y = y0 + panel_h + 18;
  cv::line(mat, {x0, bar_y}, {x0 + bar_px, bar_y}, ToScalar(kTextColor), 2);
  char label[32];
  std::snprintf(label, sizeof label, "%g m", bar_m);
  Text(mat, label, x0 + bar_px + 6, bar_y + 4, 0.4);
  const int lx = x0 + panel_w + kMargin;
  const std::pair<Rgb, const char*> entries[] = {
      {kTrain, "train only"}, {kVal, "val only"}, {kBoth, "train and val"}, {kEmptyColor, "neither"}};
  for (int j = 0; j < 4; ++j) {
    const int y = y0 + j * kRow;
    cv::rectangle(mat, cv::Rect(lx - 1, y - 1, kSwatch + 2, kSwatch + 2), ToScalar({110, 110, 110}), 1);
    cv::rectangle(mat, cv::Rect(lx, y, kSwatch, kSwatch), ToScalar(entries[j].first), cv::FILLED);
    Text(mat, entries[j].second, lx + kSwatch + 6, y + 10, 0.38);
  }
  return figure;
}

}  // namespace bev::viewer
