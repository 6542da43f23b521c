#include "eval/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/files.h"
#include "drawing/drawing.h"
#include "eval/report.h"
#include "imageio/png.h"

namespace bev::eval {
namespace {

constexpr int kMarginLeftPx = 80;
constexpr int kMarginTopPx = 50;
constexpr int kMarginBottomPx = 60;
constexpr int kLegendWidthPx = 260;
constexpr int kFont = drawing::kFontHersheySimplex;
constexpr drawing::Colour kInk{20, 20, 20};
constexpr drawing::Colour kGridInk{225, 225, 225};

// A white RGB image and the canvas OpenCV draws it through.
struct RgbPixels {
  std::vector<std::uint8_t> bytes;
  drawing::Canvas canvas;
  RgbPixels(int rows, int cols)
      : bytes(static_cast<std::size_t>(rows) * cols * 3, 255),
        canvas{bytes.data(), rows, cols, 3, static_cast<std::size_t>(cols) * 3} {}
  RgbPixels(const RgbPixels&) = delete;  // the canvas points into bytes
  RgbPixels& operator=(const RgbPixels&) = delete;
};

// Distinct colours (tab20-like), by class index.
constexpr std::uint8_t kColours[][3] = {
    {31, 119, 180},  {255, 127, 14}, {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
    {140, 86, 75},   {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207},
    {174, 199, 232}, {255, 187, 120}, {152, 223, 138}, {255, 152, 150}, {197, 176, 213},
    {196, 156, 148}, {247, 182, 210}, {199, 199, 199}, {219, 219, 141}, {158, 218, 229}};
constexpr std::size_t kNumColours = sizeof kColours / sizeof kColours[0];

void Colour(PlotSeries* s, std::size_t index) {
  const std::uint8_t* c = kColours[index % kNumColours];
  s->r = c[0];
  s->g = c[1];
  s->b = c[2];
}

std::string TickText(double v, double tick) {
  char buffer[32];
  const int digits = tick >= 1 ? 0 : tick >= 0.1 ? 1 : 2;
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, v);
  return buffer;
}

void CentredText(const drawing::Canvas& m, const std::string& text, drawing::Point centre, double scale) {
  int baseline = 0;
  const drawing::Size size = drawing::TextSize(text, kFont, scale, 1, &baseline);
  drawing::PutText(m, text, {centre.x - size.width / 2, centre.y + size.height / 2}, kFont, scale, kInk, 1,
                   drawing::kLineAntialiased);
}

}  // namespace

std::vector<std::uint8_t> RenderLineChartPng(const PlotAxes& axes, const std::vector<PlotSeries>& series) {
  // RGB order throughout (the PNG writer takes RGB), so colours are (r, g, b).
  RgbPixels plot(kPlotHeightPx, kPlotWidthPx);
  const drawing::Canvas& m = plot.canvas;
  const int left = kMarginLeftPx;
  const int top = kMarginTopPx;
  const int right = kPlotWidthPx - kLegendWidthPx;
  const int bottom = kPlotHeightPx - kMarginBottomPx;
  auto px = [&](double x) {
    return left + static_cast<int>(std::lround((x - axes.x_min) / (axes.x_max - axes.x_min) * (right - left)));
  };
  auto py = [&](double y) {
    return bottom - static_cast<int>(std::lround((y - axes.y_min) / (axes.y_max - axes.y_min) * (bottom - top)));
  };
  CentredText(m, axes.title, {kPlotWidthPx / 2, top / 2}, 0.65);
  // Grid and ticks.
  for (double x = axes.x_min; x <= axes.x_max + 1e-9; x += axes.x_tick) {
    const int X = px(x);
    drawing::Line(m, {X, top}, {X, bottom}, kGridInk, 1);
    drawing::Line(m, {X, bottom}, {X, bottom + 6}, kInk, 1);
    CentredText(m, TickText(x, axes.x_tick), {X, bottom + 18}, 0.42);
  }
  for (double y = axes.y_min; y <= axes.y_max + 1e-9; y += axes.y_tick) {
    const int Y = py(y);
    drawing::Line(m, {left, Y}, {right, Y}, kGridInk, 1);
    drawing::Line(m, {left - 6, Y}, {left, Y}, kInk, 1);
    int baseline = 0;
    const std::string t = TickText(y, axes.y_tick);
    const drawing::Size size = drawing::TextSize(t, kFont, 0.42, 1, &baseline);
    drawing::PutText(m, t, {left - 10 - size.width, Y + size.height / 2}, kFont, 0.42, kInk, 1,
                     drawing::kLineAntialiased);
  }
  drawing::Rectangle(m, drawing::Point{left, top}, drawing::Point{right, bottom}, kInk, 1);
  CentredText(m, axes.x_label, {(left + right) / 2, bottom + 42}, 0.5);
  {
    // The y label, written horizontally and rotated a quarter turn.
    int baseline = 0;
    const drawing::Size size = drawing::TextSize(axes.y_label, kFont, 0.5, 1, &baseline);
    RgbPixels label(size.height + baseline + 4, size.width + 4);
    drawing::PutText(label.canvas, axes.y_label, {2, size.height + 1}, kFont, 0.5, kInk, 1,
                     drawing::kLineAntialiased);
    RgbPixels rotated(label.canvas.cols, label.canvas.rows);
    drawing::OpenCv().rotate_90_counterclockwise(label.canvas, rotated.canvas);
    const int x0 = 6;
    const int y0 = std::max(0, (top + bottom) / 2 - rotated.canvas.rows / 2);
    if (y0 + rotated.canvas.rows <= m.rows && x0 + rotated.canvas.cols <= m.cols) {
      const drawing::Canvas into = m.Region(x0, y0, rotated.canvas.cols, rotated.canvas.rows);
      for (int row = 0; row < rotated.canvas.rows; ++row)
        std::memcpy(into.data + row * into.step, rotated.canvas.data + row * rotated.canvas.step,
                    static_cast<std::size_t>(rotated.canvas.cols) * 3);
    }
  }
  // Lines, clipped to the plot area.
  const drawing::Canvas area = m.Region(left, top, right - left + 1, bottom - top + 1);
  for (const PlotSeries& s : series) {
    const drawing::Colour colour{static_cast<double>(s.r), static_cast<double>(s.g), static_cast<double>(s.b)};
    bool have_previous = false;
    drawing::Point previous;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) {
        have_previous = false;
        continue;
      }
      const drawing::Point p{px(s.x[i]) - left, py(s.y[i]) - top};
      if (have_previous) drawing::Line(area, previous, p, colour, s.thickness, drawing::kLineAntialiased);
      else drawing::Circle(area, p, s.thickness, colour, drawing::kFilled, drawing::kLineAntialiased);
      previous = p;
      have_previous = true;
    }
  }
  // Legend.
  const int legend_x = right + 16;
  const int row_px = std::min(22, std::max(12, (bottom - top) / std::max<int>(1, series.size())));
  for (std::size_t i = 0; i < series.size(); ++i) {
    const int y = top + 8 + static_cast<int>(i) * row_px;
    drawing::Line(m, {legend_x, y}, {legend_x + 24, y},
                  {static_cast<double>(series[i].r), static_cast<double>(series[i].g),
                   static_cast<double>(series[i].b)},
                  std::max(2, series[i].thickness), drawing::kLineAntialiased);
    drawing::PutText(m, series[i].name, {legend_x + 32, y + 5}, kFont, 0.42, kInk, 1, drawing::kLineAntialiased);
  }
  return imageio::EncodePngRgb8(plot.bytes, m.cols, m.rows);
}

std::vector<std::filesystem::path> WriteEvalPlots(const EvalResult& r, const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> written;
  const records::LabelSetSpec& spec = r.spec;
  const double nan = std::nan("");
  auto write = [&](const std::string& name, const std::vector<std::uint8_t>& png) {
    const std::filesystem::path path = dir / name;
    WriteFileAtomic(path, png);
    written.push_back(path);
  };
  // IoU against distance.
  {
    const bool pon = r.options.pon;
    const auto& bins = r.totals.by_distance;
    PlotAxes axes;
    axes.title = std::string(pon ? "PON IoU" : "BEVFusion IoU (max over thresholds)") +
                 " against distance from the " + (spec.frame == "camera" ? "camera" : spec.frame + " origin") +
                 " (" + std::to_string(r.samples) + " samples)";
    axes.x_label = "distance of the cell centre (m)";
    axes.y_label = "IoU";
    axes.x_min = 0;
    axes.x_max = std::max(1.0, bins.size() * r.options.distance_bin_m);
    axes.x_tick = r.options.distance_bin_m * (bins.size() > 16 ? 2 : 1);
    std::vector<PlotSeries> series;
    PlotSeries mean{"mean over classes", {}, {}, 0, 0, 0, 5};
    for (int c = 0; c < spec.num_layers(); ++c) {
      PlotSeries s{spec.layer_names[c], {}, {}, 0, 0, 0, 2};
      Colour(&s, c);
      for (std::size_t b = 0; b < bins.size(); ++b) {
        s.x.push_back((b + 0.5) * r.options.distance_bin_m);
        std::optional<double> iou;
        if (pon) {
          if (bins[b][c].gt_visible > 0) iou = ScorePon(bins[b][c]).iou;
        } else if (bins[b][c].gt_all > 0) {
          iou = ScoreBevFusion(bins[b][c]).max_iou;
        }
        s.y.push_back(iou.value_or(nan));
      }
      series.push_back(std::move(s));
    }
    for (std::size_t b = 0; b < bins.size(); ++b) {
      mean.x.push_back((b + 0.5) * r.options.distance_bin_m);
      const std::optional<double> m = pon ? PonMean(bins[b]) : std::optional<double>(BevFusionMean(bins[b]));
      mean.y.push_back(m.value_or(nan));
    }
    // The mean first and wider, so the classes drawn over it stay visible.
    series.insert(series.begin(), std::move(mean));
    write("iou_vs_distance.png", RenderLineChartPng(axes, series));
  }
  if (!r.totals.pr.empty()) {
    std::vector<PlotSeries> all;
    for (int c = 0; c < spec.num_layers(); ++c) {
      const PrCurve curve = ComputePrCurve(r.totals.pr[c]);
      char ap[48];
      if (curve.ap) std::snprintf(ap, sizeof ap, " (AP %.3f)", *curve.ap);
      else std::snprintf(ap, sizeof ap, " (no ground truth)");
      PlotSeries s{spec.layer_names[c] + ap, curve.recall, {}, 0, 0, 0, 2};
      Colour(&s, c);
      for (const auto& p : curve.precision) s.y.push_back(p.value_or(nan));
      if (!curve.ap) s.y.assign(s.x.size(), nan);
      PlotAxes axes;
      axes.x_label = "recall";
      axes.y_label = "precision";
      axes.title = "precision-recall, " + spec.layer_names[c] + ap +
                   ", visible cells, thresholds 0.01..1.00";
      write("pr_" + spec.layer_names[c] + ".png", RenderLineChartPng(axes, {s}));
      all.push_back(std::move(s));
    }
    PlotAxes axes;
    axes.x_label = "recall";
    axes.y_label = "precision";
    axes.title = "precision-recall per class, visible cells (" + std::to_string(r.samples) + " samples)";
    write("pr_curves.png", RenderLineChartPng(axes, all));
  }
  return written;
}

}  // namespace bev::eval
