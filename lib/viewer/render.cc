#include "viewer/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "core/input_error.h"
#include "imageio/jpeg.h"
#include "imageio/png.h"
#include "viewer/palette.h"

namespace bev::viewer {
namespace {

// OpenCV only draws here; the bytes stay RGB (a Scalar is read as r, g, b).
cv::Mat Wrap(RgbImage* image) {
  return cv::Mat(image->height, image->width, CV_8UC3, image->rgb.data());
}
// A read-only view: OpenCV's header type has no const form, the data is not written.
const cv::Mat WrapConst(const RgbImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC3, const_cast<std::uint8_t*>(image.rgb.data()));
}
cv::Scalar ToScalar(Rgb c) { return cv::Scalar(c.r, c.g, c.b); }

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

void PutText(RgbImage* image, const std::string& text, int x, int baseline_y, double scale) {
  cv::Mat mat = Wrap(image);
  cv::putText(mat, text, cv::Point(x, baseline_y), kFont, scale, ToScalar(kTextColor), 1,
              cv::LINE_AA);
}

void Paste(const RgbImage& tile, int x0, int y0, RgbImage* canvas) {
  for (int y = 0; y < tile.height && y0 + y < canvas->height; ++y) {
    const std::size_t n = static_cast<std::size_t>(std::min(tile.width, canvas->width - x0)) * 3;
    std::copy_n(&tile.rgb[static_cast<std::size_t>(y) * tile.width * 3], n,
                &canvas->rgb[(static_cast<std::size_t>(y0 + y) * canvas->width + x0) * 3]);
  }
}

void FillRect(const PixelRect& r, Rgb color, RgbImage* image) {
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) image->set(x, y, color);
}

std::uint8_t Blend(std::uint8_t base, std::uint8_t over, double alpha) {
  return static_cast<std::uint8_t>(std::lround((1.0 - alpha) * base + alpha * over));
}

std::string FormatMetres(double value_m) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", value_m);
  return buffer;
}

// The pixel column of camera x = 0 in a panel, or -1 when x = 0 is off the grid.
int CameraColumnPx(const GridSpec& grid, int cell_px, const PixelRect& panel) {
  if (!(grid.x_min_m <= 0.0 && 0.0 <= grid.x_max_m())) return -1;
  return panel.x + static_cast<int>(std::lround(-grid.x_min_m / grid.resolution_m * cell_px));
}

}  // namespace

RgbImage RenderBev(const LabelBits& label, int num_classes, int layer, int cell_px) {
  BEV_CHECK(cell_px >= 1 && layer < num_classes && num_classes <= 15);
  const GridSpec& grid = label.spec();
  RgbImage image(grid.cols * cell_px, grid.rows * cell_px, kEmptyColor);
  const std::uint16_t invalid_mask = static_cast<std::uint16_t>(1u << num_classes);
  for (int row = 0; row < grid.rows; ++row) {
    const std::uint16_t* values = label.row_data(row);
    const int y0 = (grid.rows - 1 - row) * cell_px;  // far at the top
    for (int col = 0; col < grid.cols; ++col) {
      const std::uint16_t bits = values[col];
      Rgb color = kEmptyColor;
      if (bits & invalid_mask) {
        color = kInvalidColor;
      } else if (layer < 0) {
        const int top = TopClass(bits, num_classes);
        if (top >= 0) color = ClassColor(top);
      } else if (bits & (1u << layer)) {
        color = ClassColor(layer);
      }
      if (color == kEmptyColor) continue;
      for (int dy = 0; dy < cell_px; ++dy)
        for (int dx = 0; dx < cell_px; ++dx) image.set(col * cell_px + dx, y0 + dy, color);
    }
  }
  return image;
}

void OverlayLabel(const LabelBits& label, int num_classes, const Eigen::Matrix3d& intrinsics,
                  const geom::Rigid3& ego_from_camera, const OverlayOptions& options,
                  RgbImage* image) {
  const GridSpec& grid = label.spec();
  const Eigen::Matrix3d camera_from_pixel = intrinsics.inverse();
  // Only the ego z of a ray matters for the ground intersection.
  const Eigen::RowVector3d ego_z_row = ego_from_camera.linear().row(2);
  const double camera_height_m = ego_from_camera.translation().z();
  const std::uint16_t invalid_mask = static_cast<std::uint16_t>(1u << num_classes);
  for (int v = 0; v < image->height; ++v) {
    // The ray of pixel (u, v) in the camera frame is base + u * step.
    const Eigen::Vector3d base = camera_from_pixel.col(1) * v + camera_from_pixel.col(2);
    const Eigen::Vector3d step = camera_from_pixel.col(0);
    for (int u = 0; u < image->width; ++u) {
      const Eigen::Vector3d ray_camera = base + step * u;
      const double ray_ego_z = ego_z_row.dot(ray_camera);
      // Scale s with camera_height + s * ray_ego_z = 0; s <= 0 is behind the
      // camera or at the horizon.
      const double s = -camera_height_m / ray_ego_z;
      if (!(s > 0) || !std::isfinite(s)) continue;
      const auto cell = grid.CellAt(s * ray_camera.x(), s * ray_camera.z());
      if (!cell) continue;
      const std::uint16_t bits = label.at(*cell);
      Rgb color;
      if (bits & invalid_mask) {
        if (!options.shade_invalid) continue;
        color = kInvalidColor;
      } else {
        const int top = TopClass(bits, num_classes);
        if (top < 0) continue;
        color = ClassColor(top);
      }
      const Rgb old = image->at(u, v);
      image->set(u, v,
                 {Blend(old.r, color.r, options.alpha), Blend(old.g, color.g, options.alpha),
                  Blend(old.b, color.b, options.alpha)});
    }
  }
}

RgbImage DecodeCameraImage(const CameraModel& camera) {
  imageio::JpegInfo info;
  RgbImage image;
  image.rgb = imageio::DecodeJpegRgb(camera.jpeg_bytes, camera.jpeg_source, &info);
  image.width = info.width;
  image.height = info.height;
  if ((camera.width_px != 0 && camera.width_px != info.width) ||
      (camera.height_px != 0 && camera.height_px != info.height))
    throw InputError(camera.jpeg_source,
                     "image is " + std::to_string(info.width) + "x" + std::to_string(info.height) +
                         ", the dataset says " + std::to_string(camera.width_px) + "x" +
                         std::to_string(camera.height_px));
  return image;
}

RgbImage ResizeToHeight(const RgbImage& image, int height_px) {
  BEV_CHECK(image.height > 0 && height_px > 0);
  const int width_px = std::max(
      1, static_cast<int>(std::lround(static_cast<double>(image.width) * height_px / image.height)));
  RgbImage out(width_px, height_px, kBackgroundColor);
  cv::Mat dst = Wrap(&out);
  cv::resize(WrapConst(image), dst, dst.size(), 0, 0, cv::INTER_AREA);
  return out;
}

RgbImage ShrinkToWidth(const RgbImage& image, int max_width_px) {
  if (image.width <= max_width_px) return image;
  const int height_px = std::max(1, static_cast<int>(std::lround(
                                        static_cast<double>(image.height) * max_width_px /
                                        image.width)));
  RgbImage out(max_width_px, height_px, kBackgroundColor);
  cv::Mat dst = Wrap(&out);
  cv::resize(WrapConst(image), dst, dst.size(), 0, 0, cv::INTER_AREA);
  return out;
}

FigureLayout LayoutFigure(const GridSpec& grid, int cell_px, int num_bev_panels,
                          int camera_width_px, int camera_height_px) {
  BEV_CHECK(num_bev_panels >= 1 && cell_px >= 1);
  FigureLayout layout;
  const int bev_width = grid.cols * cell_px;
  const int bev_height = grid.rows * cell_px;
  for (int i = 0; i < num_bev_panels; ++i)
    layout.bev_panels.push_back({kMarginPx + i * (bev_width + kGapPx), kPanelTopPx, bev_width,
                                 bev_height});
  layout.legend = {kMarginPx + num_bev_panels * (bev_width + kGapPx), kPanelTopPx, kLegendWidthPx,
                   bev_height};
  int right = layout.legend.x + kLegendWidthPx;
  if (camera_width_px > 0 && camera_height_px > 0) {
    const int width = std::max(1, static_cast<int>(std::lround(
                                      static_cast<double>(camera_width_px) * bev_height /
                                      camera_height_px)));
    layout.camera = {right + kGapPx, kPanelTopPx, width, bev_height};
    right = layout.camera.x + width;
  }
  layout.width = right + kMarginPx;
  layout.height = kPanelTopPx + bev_height + kScaleBandPx + kMarginPx;
  return layout;
}

RgbImage RenderFigure(const LabelBits& label, std::span<const std::string> class_names,
                      const FigureOptions& options, const CameraModel* camera) {
  const int num_classes = static_cast<int>(class_names.size());
  const GridSpec& grid = label.spec();
  std::vector<int> layers = options.layers;
  if (layers.empty()) layers.push_back(-1);

  RgbImage camera_image;
  if (camera != nullptr) {
    camera_image = DecodeCameraImage(*camera);
    OverlayLabel(label, num_classes, camera->intrinsics, camera->ego_from_camera, options.overlay,
                 &camera_image);
  }
  const FigureLayout layout =
      LayoutFigure(grid, options.cell_px, static_cast<int>(layers.size()), camera_image.width,
                   camera_image.height);
  // The legend needs n + 2 rows; a tiny grid must not clip it.
  const int legend_bottom = kPanelTopPx + (num_classes + 2) * kLegendRowPx;
  const int height = std::max(layout.height, legend_bottom + kMarginPx);
  RgbImage figure(layout.width, height, kBackgroundColor);

  PutText(&figure, options.title, kMarginPx, kMarginPx + 14, 0.5);
  const std::string extent = "x " + FormatMetres(grid.x_min_m) + ".." +
                             FormatMetres(grid.x_max_m()) + " m, z " +
                             FormatMetres(grid.z_min_m) + ".." + FormatMetres(grid.z_max_m()) +
                             " m";
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const PixelRect& panel = layout.bev_panels[i];
    Paste(RenderBev(label, num_classes, layers[i], options.cell_px), panel.x, panel.y, &figure);
    const std::string caption =
        layers[i] < 0 ? "all classes, " + extent : class_names[static_cast<std::size_t>(layers[i])];
    PutText(&figure, caption, panel.x, kPanelTopPx - 5, 0.4);
    // Camera marker: apex on the panel's bottom edge (z = z_min) at x = 0.
    const int marker_x = CameraColumnPx(grid, options.cell_px, panel);
    if (marker_x >= 0) {
      const int bottom = panel.y + panel.height;
      const cv::Point triangle[3] = {{marker_x, bottom}, {marker_x - 6, bottom + 10},
                                     {marker_x + 6, bottom + 10}};
      cv::Mat mat = Wrap(&figure);
      cv::fillConvexPoly(mat, triangle, 3, ToScalar(kCameraMarkerColor));
    }
  }

  // Scale bar under panel 0.
  {
    const PixelRect& panel = layout.bev_panels[0];
    const int x0 = panel.x + kScaleBarInsetPx;
    const int length_px =
        static_cast<int>(std::lround(kScaleBarLengthM / grid.resolution_m * options.cell_px));
    const int y = panel.y + panel.height + kScaleBarOffsetPx;
    cv::Mat mat = Wrap(&figure);
    cv::line(mat, {x0, y}, {x0 + length_px, y}, ToScalar(kTextColor), 2);
    cv::line(mat, {x0, y - 5}, {x0, y}, ToScalar(kTextColor), 1);
    cv::line(mat, {x0 + length_px, y - 5}, {x0 + length_px, y}, ToScalar(kTextColor), 1);
    PutText(&figure, FormatMetres(kScaleBarLengthM) + " m", x0 + length_px + 6, y + 4, 0.4);
  }

  // Legend: every class in bit order, then INVALID, then "no class".
  for (int j = 0; j < num_classes + 2; ++j) {
    const int y = layout.legend.y + j * kLegendRowPx;
    const Rgb color = j < num_classes ? ClassColor(j) : j == num_classes ? kInvalidColor : kEmptyColor;
    const std::string name = j < num_classes ? std::to_string(j) + " " + class_names[j]
                             : j == num_classes ? std::to_string(j) + " INVALID"
                                                : "no class";
    cv::Mat mat = Wrap(&figure);
    // The frame lies outside the swatch so the swatch keeps the exact colour.
    cv::rectangle(mat, cv::Rect(layout.legend.x - 1, y - 1, kLegendSwatchPx + 2, kLegendSwatchPx + 2),
                  ToScalar({110, 110, 110}), 1);
    FillRect({layout.legend.x, y, kLegendSwatchPx, kLegendSwatchPx}, color, &figure);
    PutText(&figure, name, layout.legend.x + kLegendSwatchPx + 6, y + 10, 0.38);
  }

  if (camera != nullptr) {
    Paste(ResizeToHeight(camera_image, layout.camera.height), layout.camera.x, layout.camera.y,
          &figure);
    PutText(&figure, "camera, label on the ground (z_ego = 0)", layout.camera.x, kPanelTopPx - 5,
            0.4);
  }
  return figure;
}

RgbImage TileImages(std::span<const RgbImage> tiles, int columns) {
  BEV_CHECK(!tiles.empty());
  const int n = static_cast<int>(tiles.size());
  columns = std::clamp(columns, 1, n);
  const int rows = (n + columns - 1) / columns;
  int cell_width = 0;
  int cell_height = 0;
  for (const RgbImage& tile : tiles) {
    cell_width = std::max(cell_width, tile.width);
    cell_height = std::max(cell_height, tile.height);
  }
  RgbImage sheet(columns * cell_width + (columns - 1) * kGapPx,
                 rows * cell_height + (rows - 1) * kGapPx, kBackgroundColor);
  for (int i = 0; i < n; ++i)
    Paste(tiles[i], (i % columns) * (cell_width + kGapPx), (i / columns) * (cell_height + kGapPx),
          &sheet);
  return sheet;
}

std::vector<std::uint8_t> EncodeFigurePng(const RgbImage& image) {
  return imageio::EncodePngRgb8(image.rgb, image.width, image.height);
}

}  // namespace bev::viewer
