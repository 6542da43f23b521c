#include "viewer/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

#include "core/input_error.h"
#include "imageio/jpeg.h"
#include "imageio/png.h"
#include "viewer/palette.h"
#include "viewer/rgb_canvas.h"

namespace bev::viewer {
namespace {

constexpr int kFont = drawing::kFontHersheySimplex;

// `text` shortened in the middle ("abc...xyz") until it fits `max_width_px`
// at `scale` (long Argoverse keys would run off the figure).
std::string FitText(const std::string& text, int max_width_px, double scale) {
  auto width = [&](const std::string& t) {
    int baseline = 0;
    return drawing::TextSize(t, kFont, scale, 1, &baseline).width;
  };
  if (width(text) <= max_width_px) return text;
  for (std::size_t keep = text.size(); keep > 2; --keep) {
    const std::size_t head = keep / 2;
    const std::string shortened = text.substr(0, head) + "..." + text.substr(text.size() - (keep - head));
    if (width(shortened) <= max_width_px) return shortened;
  }
  return "...";
}

void PutText(RgbImage* image, const std::string& text, int x, int baseline_y, double scale) {
  drawing::PutText(CanvasOf(image), text, {x, baseline_y}, kFont, scale, ColourOf(kTextColor), 1,
                   drawing::kLineAntialiased);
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

int PanelWidthCells(const GridSpec& grid, PanelOrientation orientation) {
  return orientation == PanelOrientation::kForwardY ? grid.rows : grid.cols;
}
int PanelHeightCells(const GridSpec& grid, PanelOrientation orientation) {
  return orientation == PanelOrientation::kForwardY ? grid.cols : grid.rows;
}

Eigen::Vector2d PanelPointPx(const GridSpec& grid, PanelOrientation orientation, int cell_px,
                             double plane_x_m, double plane_z_m) {
  const double scale = cell_px / grid.resolution_m;
  switch (orientation) {
    case PanelOrientation::kCameraFarUp:
      return {(plane_x_m - grid.x_min_m) * scale, (grid.z_max_m() - plane_z_m) * scale};
    case PanelOrientation::kForwardX:
      return {(grid.x_max_m() - plane_x_m) * scale, (grid.z_max_m() - plane_z_m) * scale};
    case PanelOrientation::kForwardY:
      return {(plane_z_m - grid.z_min_m) * scale, (grid.x_max_m() - plane_x_m) * scale};
  }
  return {0, 0};
}

RgbImage RenderBev(const Label& label, int num_classes, int layer, int cell_px,
                   const PanelStyle& style) {
  BEV_CHECK(cell_px >= 1 && layer < num_classes && num_classes <= kMaxLayers);
  const GridSpec& grid = label.spec();
  const PanelOrientation orientation = style.orientation;
  RgbImage image(PanelWidthCells(grid, orientation) * cell_px,
                 PanelHeightCells(grid, orientation) * cell_px, kEmptyColor);
  const std::uint64_t invalid_mask = std::uint64_t{1} << num_classes;
  for (int row = 0; row < grid.rows; ++row) {
    const std::uint64_t* values = label.row_data(row);
    for (int col = 0; col < grid.cols; ++col) {
      const std::uint64_t bits = values[col];
      Rgb color = kEmptyColor;
      if (bits & invalid_mask) {
        color = kInvalidColor;
      } else if (layer < 0) {
        const int top = style.draw_order.empty() ? TopClass(bits, num_classes)
                                                 : TopClassInOrder(bits, style.draw_order);
        if (top >= 0) color = ClassColor(top);
      } else if (bits & (std::uint64_t{1} << layer)) {
        color = ClassColor(layer);
      }
      if (color == kEmptyColor) continue;
      // The cell's top-left corner on the screen.
      int x0 = col;
      int y0 = grid.rows - 1 - row;  // far (or forward) at the top
      if (orientation == PanelOrientation::kForwardX) {
        x0 = grid.cols - 1 - col;  // +y (left) to the left
      } else if (orientation == PanelOrientation::kForwardY) {
        x0 = row;                  // +x to the right
        y0 = grid.cols - 1 - col;  // +y (forward) at the top
      }
      x0 *= cell_px;
      y0 *= cell_px;
      for (int dy = 0; dy < cell_px; ++dy)
        for (int dx = 0; dx < cell_px; ++dx) image.set(x0 + dx, y0 + dy, color);
    }
  }
  return image;
}

void OverlayLabel(const Label& label, int num_classes, const Eigen::Matrix3d& intrinsics,
                  const geom::Rigid3& ego_from_camera, const OverlayOptions& options,
                  RgbImage* image, const geom::Rigid3* view_from_ego) {
  // Ground labels: camera point -> ego -> view (x, y), as 2 x 3 rows.
  Eigen::Matrix<double, 2, 3> view_xy_from_camera = Eigen::Matrix<double, 2, 3>::Zero();
  Eigen::Vector2d view_xy_offset = Eigen::Vector2d::Zero();
  if (view_from_ego != nullptr) {
    const double yaw = std::atan2(view_from_ego->linear()(1, 0), view_from_ego->linear()(0, 0));
    Eigen::Matrix2d rotation;
    rotation << std::cos(yaw), -std::sin(yaw), std::sin(yaw), std::cos(yaw);
    view_xy_from_camera = rotation * ego_from_camera.linear().topRows<2>();
    view_xy_offset = rotation * ego_from_camera.translation().head<2>() +
                     view_from_ego->translation().head<2>();
  }
  const GridSpec& grid = label.spec();
  const Eigen::Matrix3d camera_from_pixel = intrinsics.inverse();
  // Only the ego z of a ray matters for the ground intersection.
  const Eigen::RowVector3d ego_z_row = ego_from_camera.linear().row(2);
  const double camera_height_m = ego_from_camera.translation().z();
  const std::uint64_t invalid_mask = std::uint64_t{1} << num_classes;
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
      std::optional<CellIndex> cell;
      if (view_from_ego == nullptr) {
        cell = grid.CellAt(s * ray_camera.x(), s * ray_camera.z());
      } else {
        const Eigen::Vector2d view_xy = view_xy_from_camera * (s * ray_camera) + view_xy_offset;
        cell = grid.CellAt(view_xy.y(), view_xy.x());  // plane x = view y, plane z = view x
      }
      if (!cell) continue;
      const std::uint64_t bits = label.at(*cell);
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
  drawing::OpenCv().resize_area(CanvasOf(image), CanvasOf(&out));
  return out;
}

RgbImage ShrinkToWidth(const RgbImage& image, int max_width_px) {
  if (image.width <= max_width_px) return image;
  const int height_px = std::max(1, static_cast<int>(std::lround(
                                        static_cast<double>(image.height) * max_width_px /
                                        image.width)));
  RgbImage out(max_width_px, height_px, kBackgroundColor);
  drawing::OpenCv().resize_area(CanvasOf(image), CanvasOf(&out));
  return out;
}

FigureLayout LayoutFigure(const GridSpec& grid, int cell_px, int num_bev_panels,
                          int camera_width_px, int camera_height_px,
                          PanelOrientation orientation) {
  BEV_CHECK(num_bev_panels >= 1 && cell_px >= 1);
  FigureLayout layout;
  const int bev_width = PanelWidthCells(grid, orientation) * cell_px;
  const int bev_height = PanelHeightCells(grid, orientation) * cell_px;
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

namespace {

// view_from_ego reduced to the ground plane: yaw and x, y (roll, pitch and z
// dropped, as the label's view frame drops them).
struct Planar {
  double cos_yaw = 1, sin_yaw = 0, tx = 0, ty = 0;
  explicit Planar(const geom::Rigid3& view_from_ego) {
    const double yaw = std::atan2(view_from_ego.linear()(1, 0), view_from_ego.linear()(0, 0));
    cos_yaw = std::cos(yaw);
    sin_yaw = std::sin(yaw);
    tx = view_from_ego.translation().x();
    ty = view_from_ego.translation().y();
  }
  Eigen::Vector2d Point(double x, double y) const {
    return {cos_yaw * x - sin_yaw * y + tx, sin_yaw * x + cos_yaw * y + ty};
  }
  Eigen::Vector2d Direction(double x, double y) const {
    return {cos_yaw * x - sin_yaw * y, sin_yaw * x + cos_yaw * y};
  }
};

// Ground views: the camera frusta (1 px lines, not antialiased, so they keep
// their exact colour), then the ego car over them, clipped to the
// panel (drawn into `panel_px`, a view of the figure).
void DrawGroundMarkers(const GroundMarkers& markers, const GridSpec& grid,
                       PanelOrientation orientation, int cell_px, const drawing::Canvas& panel_px) {
  const Planar planar(markers.view_from_ego);
  // View (x, y) -> panel pixel; the plane's x axis is the view's y.
  auto to_px = [&](const Eigen::Vector2d& view_xy) {
    const Eigen::Vector2d p = PanelPointPx(grid, orientation, cell_px, view_xy.y(), view_xy.x());
    return drawing::Point{static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y()))};
  };
  // A third of the panel's longer side: long enough to read the direction,
  // short enough not to hatch the whole label.
  const double ray_m = std::max(grid.cols, grid.rows) * grid.resolution_m / 3.0;
  for (const CameraFrustum& camera : markers.cameras) {
    const Eigen::Vector3d& origin_ego = camera.ego_from_camera.translation();
    const Eigen::Vector2d origin = planar.Point(origin_ego.x(), origin_ego.y());
    const double fx = camera.intrinsics(0, 0);
    const double cx = camera.intrinsics(0, 2);
    if (!(fx > 0) || camera.width_px <= 0) continue;
    for (const double u : {0.0, static_cast<double>(camera.width_px)}) {
      const Eigen::Vector3d ray_ego = camera.ego_from_camera.linear() * Eigen::Vector3d((u - cx) / fx, 0, 1);
      Eigen::Vector2d direction = planar.Direction(ray_ego.x(), ray_ego.y());
      if (direction.norm() < 1e-9) continue;  // looking straight down
      direction.normalize();
      drawing::Line(panel_px, to_px(origin), to_px(origin + ray_m * direction), ColourOf(kFrustumColor), 1,
                    drawing::kLine8);
    }
  }
  // The car: rear axle at the ego origin, 1 m overhang behind, pointed nose.
  // At least 14 px long so it stays visible on coarse grids.
  const double length_m = 4.6;
  const double scale = std::max(1.0, 14.0 * grid.resolution_m / cell_px / length_m);
  const double outline[5][2] = {{-1.0, -0.95}, {3.0, -0.95}, {3.6, 0.0}, {3.0, 0.95}, {-1.0, 0.95}};
  drawing::Point car[5];
  for (int k = 0; k < 5; ++k)
    car[k] = to_px(planar.Point(scale * outline[k][0], scale * outline[k][1]));
  drawing::FillConvexPoly(panel_px, car, 5, ColourOf(kCameraMarkerColor), drawing::kLineAntialiased);
  const drawing::Point* polygon[1] = {car};
  const int count[1] = {5};
  drawing::OpenCv().polylines(panel_px, polygon, count, 1, true, ColourOf(kTextColor), 1, drawing::kLineAntialiased);
}

std::string PanelCaption(LabelFrame frame, PanelOrientation orientation, const GridSpec& grid) {
  const std::string x = FormatMetres(grid.z_min_m) + ".." + FormatMetres(grid.z_max_m()) + " m";
  const std::string y = FormatMetres(grid.x_min_m) + ".." + FormatMetres(grid.x_max_m()) + " m";
  const std::string name(LabelFrameName(frame));
  switch (orientation) {
    case PanelOrientation::kCameraFarUp:
      return "x " + y + ", z " + x;
    case PanelOrientation::kForwardX:
      return name + " x " + x + " up, y " + y + " left";
    case PanelOrientation::kForwardY:
      return name + " y " + y + " up, x " + x + " right";
  }
  return "";
}

}  // namespace

RgbImage RenderFigure(const Label& label, std::span<const std::string> class_names,
                      const FigureOptions& options, const CameraModel* camera) {
  const int num_classes = static_cast<int>(class_names.size());
  const GridSpec& grid = label.spec();
  const PanelOrientation orientation = options.style.orientation;
  const bool ground_view = orientation != PanelOrientation::kCameraFarUp;
  std::vector<int> layers = options.layers;
  if (layers.empty()) layers.push_back(-1);

  RgbImage camera_image;
  if (camera != nullptr && !ground_view) {
    camera_image = DecodeCameraImage(*camera);
    OverlayLabel(label, num_classes, camera->intrinsics, camera->ego_from_camera, options.overlay,
                 &camera_image);
  }
  const FigureLayout layout =
      LayoutFigure(grid, options.cell_px, static_cast<int>(layers.size()), camera_image.width,
                   camera_image.height, orientation);
  // The legend needs n + 2 rows (ground views: + the car and the camera
  // lines); a tiny grid must not clip it.
  const bool marker_rows = ground_view && options.ground != nullptr;
  const int legend_rows =
      num_classes + 2 + (marker_rows ? 1 + (options.ground->cameras.empty() ? 0 : 1) : 0);
  const int legend_bottom = kPanelTopPx + legend_rows * kLegendRowPx;
  const int height = std::max(layout.height, legend_bottom + kMarginPx);

  // Ground views with camera images: thumbnails right of the legend, 3 a row,
  // together as high as the panel, the label painted on each one's ground.
  std::vector<RgbImage> thumbs;
  int thumb_width = 0;
  int thumb_height = 0;
  const int thumb_columns =
      marker_rows ? std::min<int>(3, static_cast<int>(options.ground->images.size())) : 0;
  if (thumb_columns > 0) {
    const int count = static_cast<int>(options.ground->images.size());
    const int rows = (count + thumb_columns - 1) / thumb_columns;
    thumb_height = std::max(16, (layout.bev_panels[0].height - (rows - 1) * kThumbGapPx) / rows);
    for (const CameraModel& model : options.ground->images) {
      const RgbImage full = DecodeCameraImage(model);
      RgbImage thumb = ResizeToHeight(full, thumb_height);
      // The thumbnail's own intrinsics: pixel centres scale about -0.5.
      const double sx = static_cast<double>(thumb.width) / full.width;
      const double sy = static_cast<double>(thumb.height) / full.height;
      Eigen::Matrix3d intrinsics = model.intrinsics;
      intrinsics.row(0) *= sx;
      intrinsics.row(1) *= sy;
      intrinsics(0, 2) += 0.5 * sx - 0.5;
      intrinsics(1, 2) += 0.5 * sy - 0.5;
      OverlayLabel(label, num_classes, intrinsics, model.ego_from_camera, options.overlay, &thumb,
                   &options.ground->view_from_ego);
      thumb_width = std::max(thumb_width, thumb.width);
      thumbs.push_back(std::move(thumb));
    }
  }
  const int thumbs_x = layout.legend.x + kLegendWidthPx + kGapPx;
  const int width = thumbs.empty() ? layout.width
                                   : thumbs_x + thumb_columns * thumb_width +
                                         (thumb_columns - 1) * kThumbGapPx + kMarginPx;
  RgbImage figure(width, height, kBackgroundColor);
  for (std::size_t k = 0; k < thumbs.size(); ++k) {
    const int x = thumbs_x + static_cast<int>(k % thumb_columns) * (thumb_width + kThumbGapPx);
    const int y = kPanelTopPx + static_cast<int>(k / thumb_columns) * (thumb_height + kThumbGapPx);
    Paste(thumbs[k], x, y, &figure);
    if (k < options.ground->image_names.size()) {
      const std::string name = FitText(options.ground->image_names[k], thumbs[k].width - 4, 0.35);
      int baseline = 0;
      const drawing::Size size = drawing::TextSize(name, kFont, 0.35, 1, &baseline);
      FillRect({x, y, std::min(thumbs[k].width, size.width + 6), size.height + baseline + 4},
               kBackgroundColor, &figure);
      PutText(&figure, name, x + 3, y + size.height + 2, 0.35);
    }
  }
  if (!thumbs.empty())
    PutText(&figure, "cameras, label on the ground (z_ego = 0)", thumbs_x, kPanelTopPx - 5, 0.4);

  PutText(&figure, FitText(options.title, figure.width - 2 * kMarginPx, 0.5), kMarginPx,
          kMarginPx + 14, 0.5);
  const std::string extent = PanelCaption(options.frame, orientation, grid);
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const PixelRect& panel = layout.bev_panels[i];
    Paste(RenderBev(label, num_classes, layers[i], options.cell_px, options.style), panel.x,
          panel.y, &figure);
    const std::string caption =
        layers[i] < 0 ? (ground_view ? extent : "all classes, " + extent)
                      : class_names[static_cast<std::size_t>(layers[i])];
    // A caption may run over the gap, and the last one over the legend column.
    const int caption_width =
        panel.width + (i + 1 == layers.size() ? kGapPx + kLegendWidthPx : kGapPx / 2);
    PutText(&figure, FitText(caption, caption_width, 0.4), panel.x, kPanelTopPx - 5, 0.4);
    if (ground_view) {
      if (options.ground != nullptr) {
        DrawGroundMarkers(*options.ground, grid, orientation, options.cell_px,
                          CanvasOf(&figure).Region(panel.x, panel.y, panel.width, panel.height));
      }
      continue;
    }
    // Camera marker: apex on the panel's bottom edge (z = z_min) at x = 0.
    const int marker_x = CameraColumnPx(grid, options.cell_px, panel);
    if (marker_x >= 0) {
      const int bottom = panel.y + panel.height;
      const drawing::Point triangle[3] = {{marker_x, bottom}, {marker_x - 6, bottom + 10},
                                          {marker_x + 6, bottom + 10}};
      drawing::FillConvexPoly(CanvasOf(&figure), triangle, 3, ColourOf(kCameraMarkerColor));
    }
  }

  // Scale bar under panel 0.
  {
    const PixelRect& panel = layout.bev_panels[0];
    const int x0 = panel.x + kScaleBarInsetPx;
    const int length_px =
        static_cast<int>(std::lround(kScaleBarLengthM / grid.resolution_m * options.cell_px));
    const int y = panel.y + panel.height + kScaleBarOffsetPx;
    const drawing::Canvas mat = CanvasOf(&figure);
    drawing::Line(mat, {x0, y}, {x0 + length_px, y}, ColourOf(kTextColor), 2);
    drawing::Line(mat, {x0, y - 5}, {x0, y}, ColourOf(kTextColor), 1);
    drawing::Line(mat, {x0 + length_px, y - 5}, {x0 + length_px, y}, ColourOf(kTextColor), 1);
    PutText(&figure, FormatMetres(kScaleBarLengthM) + " m", x0 + length_px + 6, y + 4, 0.4);
  }
  // Legend: every class in bit order, then INVALID, then "no class".
  for (int j = 0; j < num_classes + 2; ++j) {
    const int y = layout.legend.y + j * kLegendRowPx;
    const Rgb color = j < num_classes ? ClassColor(j) : j == num_classes ? kInvalidColor : kEmptyColor;
    const std::string name = j < num_classes ? std::to_string(j) + " " + class_names[j]
                             : j == num_classes ? std::to_string(j) + " INVALID"
                                                : "no class";
    // The frame lies outside the swatch so the swatch keeps the exact colour.
    drawing::Rectangle(CanvasOf(&figure), layout.legend.x - 1, y - 1, kLegendSwatchPx + 2, kLegendSwatchPx + 2,
                       ColourOf({110, 110, 110}), 1);
    FillRect({layout.legend.x, y, kLegendSwatchPx, kLegendSwatchPx}, color, &figure);
    PutText(&figure, name, layout.legend.x + kLegendSwatchPx + 6, y + 10, 0.38);
  }
  // Ground views: what the marks over the panel are (a red swatch, a magenta line).
  if (marker_rows) {
    int y = layout.legend.y + (num_classes + 2) * kLegendRowPx;
    FillRect({layout.legend.x, y, kLegendSwatchPx, kLegendSwatchPx}, kCameraMarkerColor, &figure);
    PutText(&figure, FitText(options.ground->note, kLegendWidthPx - kLegendSwatchPx - 6, 0.38),
            layout.legend.x + kLegendSwatchPx + 6, y + 10, 0.38);
    if (!options.ground->cameras.empty()) {
      y += kLegendRowPx;
      drawing::Line(CanvasOf(&figure), {layout.legend.x, y + kLegendSwatchPx / 2},
                    {layout.legend.x + kLegendSwatchPx - 1, y + kLegendSwatchPx / 2}, ColourOf(kFrustumColor), 2);
      PutText(&figure, "camera fields of view", layout.legend.x + kLegendSwatchPx + 6, y + 10,
              0.38);
    }
  }

  if (!camera_image.rgb.empty()) {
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
