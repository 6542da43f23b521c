#include "viewer/fused_map_figure.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "viewer/palette.h"
#include "viewer/rgb_canvas.h"

namespace bev::viewer {

namespace {

constexpr int kMargin = 12;
constexpr int kTitle = 28;
constexpr int kLegendWidth = 200;
constexpr int kRow = 16;
constexpr int kSwatch = 12;
constexpr int kBelow = 34;  // scale bar

void Text(const drawing::Canvas& mat, const std::string& text, int x, int y, double scale) {
  drawing::PutText(mat, text, {x, y}, drawing::kFontHersheySimplex, scale, ColourOf(kTextColor), 1,
                   drawing::kLineAntialiased);
}

// A round scale-bar length near a fifth of the panel.
double ScaleBarMetres(double panel_m) {
  const double target = panel_m / 5;
  double step = std::pow(10.0, std::floor(std::log10(std::max(target, 1e-3))));
  for (double m : {5.0, 2.0, 1.0})
    if (step * m <= target) return step * m;
  return step;
}

// Cells drawn as scale x scale blocks: the panel fits about 600 px.
int PanelScale(int width, int height) { return std::max(1, 600 / std::max(1, std::max(width, height))); }

// Fills the panel at (x0, y0) with colour_of(row * width + col) per cell.
template <typename ColourOf>
void PaintCells(RgbImage& figure, int x0, int y0, int width, int height, int scale, ColourOf colour_of) {
  for (int r = 0; r < height; ++r)
    for (int c = 0; c < width; ++c) {
      const Rgb colour = colour_of(static_cast<std::size_t>(r) * width + c);
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) {
          std::uint8_t* px = &figure.rgb[(static_cast<std::size_t>(y0 + r * scale + dy) * figure.width + x0 +
                                          c * scale + dx) * 3];
          px[0] = colour.r;
          px[1] = colour.g;
          px[2] = colour.b;
        }
    }
}

// A scale bar under a panel of `width` cells of `resolution_m` at `scale` px.
void DrawScaleBar(const drawing::Canvas& mat, int x0, int panel_bottom, int width, double resolution_m, int scale) {
  const double bar_m = ScaleBarMetres(width * resolution_m);
  const int bar_px = static_cast<int>(std::lround(bar_m / resolution_m * scale));
  const int bar_y = panel_bottom + 18;
  drawing::Line(mat, {x0, bar_y}, {x0 + bar_px, bar_y}, ColourOf(kTextColor), 2);
  char label[32];
  std::snprintf(label, sizeof label, "%g m", bar_m);
  Text(mat, label, x0 + bar_px + 6, bar_y + 4, 0.4);
}

// One legend row j: a framed swatch and its name.
void DrawLegendRow(const drawing::Canvas& mat, int lx, int y0, int j, Rgb colour, const std::string& name) {
  const int y = y0 + j * kRow;
  drawing::Rectangle(mat, lx - 1, y - 1, kSwatch + 2, kSwatch + 2, ColourOf({110, 110, 110}), 1);
  drawing::Rectangle(mat, lx, y, kSwatch, kSwatch, ColourOf(colour), drawing::kFilled);
  Text(mat, name, lx + kSwatch + 6, y + 10, 0.38);
}

}  // namespace

RgbImage RenderFusedMapFigure(const FusedMapPicture& p) {
  const int scale = PanelScale(p.width, p.height);
  const int panel_w = p.width * scale, panel_h = p.height * scale;
  const int layers = static_cast<int>(p.probability.size());
  const int legend_rows = layers + 3;
  const int width = kMargin + panel_w + kMargin + kLegendWidth + kMargin;
  const int height = kTitle + std::max(panel_h + kBelow, legend_rows * kRow) + kMargin;
  RgbImage figure(width, height, kBackgroundColor);
  const int x0 = kMargin, y0 = kTitle;
  PaintCells(figure, x0, y0, p.width, p.height, scale, [&](std::size_t at) {
    Rgb colour = kInvalidColor;
    if (p.count[at] > 0) {
      colour = kEmptyColor;
      for (int k = 0; k < layers; ++k)
        if (p.probability[k][at] > 0.5f) colour = ClassColor(p.layer_bits[k]);
    }
    return colour;
  });
  const drawing::Canvas mat = CanvasOf(&figure);
  if (!p.trajectory_px.empty()) {
    std::vector<drawing::Point> points;
    for (const auto& [x, y] : p.trajectory_px)
      points.push_back({x0 + static_cast<int>(std::lround(x * scale)), y0 + static_cast<int>(std::lround(y * scale))});
    const drawing::Canvas panel = mat.Region(x0, y0, panel_w, panel_h);
    for (drawing::Point& pt : points) pt = {pt.x - x0, pt.y - y0};
    drawing::Polylines(panel, {points}, false, ColourOf(kCameraMarkerColor), 2, drawing::kLineAntialiased);
    drawing::Circle(panel, points.front(), 5, ColourOf(kCameraMarkerColor), 2, drawing::kLineAntialiased);
  }
  Text(mat, p.title, kMargin, 19, 0.5);
  DrawScaleBar(mat, x0, y0 + panel_h, p.width, p.resolution_m, scale);
  // Legend: layers in order, then unobserved, observed without a layer, trajectory.
  const int lx = x0 + panel_w + kMargin;
  for (int j = 0; j < legend_rows; ++j) {
    if (j < layers)
      DrawLegendRow(mat, lx, y0, j, ClassColor(p.layer_bits[j]), p.layer_names[j] + " > 0.5");
    else if (j == layers)
      DrawLegendRow(mat, lx, y0, j, kInvalidColor, "never observed");
    else if (j == layers + 1)
      DrawLegendRow(mat, lx, y0, j, kEmptyColor, "observed, no layer");
    else
      DrawLegendRow(mat, lx, y0, j, kCameraMarkerColor, "ego trajectory (o: start)");
  }
  return figure;
}

RgbImage RenderOverlapFigure(const OverlapPicture& p) {
  static constexpr Rgb kTrain{31, 119, 180}, kVal{255, 127, 14}, kBoth{214, 39, 40};
  const int scale = PanelScale(p.width, p.height);
  const int panel_w = p.width * scale, panel_h = p.height * scale;
  const int width = kMargin + panel_w + kMargin + kLegendWidth + kMargin;
  const int height = kTitle + std::max(panel_h + kBelow, 4 * kRow) + kMargin;
  RgbImage figure(std::max(width, 760), height, kBackgroundColor);
  const int x0 = kMargin, y0 = kTitle;
  PaintCells(figure, x0, y0, p.width, p.height, scale, [&](std::size_t at) {
    const std::uint8_t s = p.cells[at];
    return s == 3 ? kBoth : s == 2 ? kVal : s == 1 ? kTrain : kEmptyColor;
  });
  const drawing::Canvas mat = CanvasOf(&figure);
  Text(mat, p.title, kMargin, 19, 0.45);
  DrawScaleBar(mat, x0, y0 + panel_h, p.width, p.resolution_m, scale);
  const int lx = x0 + panel_w + kMargin;
  const std::pair<Rgb, const char*> entries[] = {
      {kTrain, "train only"}, {kVal, "val only"}, {kBoth, "train and val"}, {kEmptyColor, "neither"}};
  for (int j = 0; j < 4; ++j) DrawLegendRow(mat, lx, y0, j, entries[j].first, entries[j].second);
  return figure;
}

}  // namespace bev::viewer
