#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/evaluate.h"

namespace bev::eval {

// Every figure is kPlotWidthPx x kPlotHeightPx, 8-bit RGB PNG: title on top,
// the plot area with ticked, labelled axes, the legend to its right.
inline constexpr int kPlotWidthPx = 1000;
inline constexpr int kPlotHeightPx = 640;

struct PlotSeries {
  std::string name;
  std::vector<double> x;
  std::vector<double> y;  // NaN: no point (the line breaks)
  std::uint8_t r = 0, g = 0, b = 0;
  int thickness = 2;
};

struct PlotAxes {
  std::string title;
  std::string x_label;  // with its unit
  std::string y_label;
  double x_min = 0, x_max = 1, x_tick = 0.1;
  double y_min = 0, y_max = 1, y_tick = 0.1;
};

// A line chart as PNG bytes (drawn with OpenCV imgproc).
std::vector<std::uint8_t> RenderLineChartPng(const PlotAxes& axes, const std::vector<PlotSeries>& series);

// Writes into `dir`: iou_vs_distance.png (PON IoU, or BEVFusion's max-over-t
// IoU when only that protocol runs, per class and their mean, against the
// distance bin centre), and, when the result has PR histograms,
// pr_curves.png (all classes, AP in the legend) and pr_<layer>.png per
// class. Returns the paths written.
std::vector<std::filesystem::path> WriteEvalPlots(const EvalResult& result, const std::filesystem::path& dir);

}  // namespace bev::eval
