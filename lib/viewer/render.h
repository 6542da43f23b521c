#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/grid.h"
#include "geom/pose.h"
#include "viewer/label_set.h"
#include "viewer/rgb_image.h"

namespace bev::viewer {

// A pinhole camera and its image, as the tool finds them in a dataset. Pixel
// (u, v) has its centre at integer coordinates: u = fx * x / z + cx.
struct CameraModel {
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();
  int width_px = 0;   // 0: take the JPEG's size
  int height_px = 0;
  // Camera frame (x right, y down, z forward) -> ego body frame (z up). The
  // ground is the ego plane z = 0.
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();
  std::vector<std::uint8_t> jpeg_bytes;
  std::string jpeg_source;  // file name, for error messages
};

// How a panel puts the label's cells on the screen (x right, y down):
//   kCameraFarUp: camera labels (v1): row r (depth) upwards, far at the top;
//     col c (camera x) to the right. Panel cols x rows cells.
//   kForwardX: ego-type frames, x forward: row i (view x) upwards, col j
//     (view +y = left) to the LEFT, so the car's forward is up and its left is
//     left. Panel ny x nx cells.
//   kForwardY: frames whose +y is forward (nuScenes LIDAR_TOP: x right, y
//     forward): col j (view y) upwards, row i (view x) to the right. Panel
//     nx x ny cells.
enum class PanelOrientation { kCameraFarUp, kForwardX, kForwardY };

// Panel size in cells (width, height) for `grid` drawn with `orientation`.
int PanelWidthCells(const GridSpec& grid, PanelOrientation orientation);
int PanelHeightCells(const GridSpec& grid, PanelOrientation orientation);
// The panel pixel (x right, y down; fractional, from the panel's top-left
// corner) of a point of the label's plane in GridSpec coordinates: plane_x
// along the columns, plane_z along the rows (v2: plane_x = view y, plane_z =
// view x).
Eigen::Vector2d PanelPointPx(const GridSpec& grid, PanelOrientation orientation, int cell_px,
                             double plane_x_m, double plane_z_m);

struct PanelStyle {
  PanelOrientation orientation = PanelOrientation::kCameraFarUp;
  // The composite's stacking order, bottom first (class indices); empty: index
  // order (the highest index on top).
  std::vector<int> draw_order;
};

// One BEV panel. Layer -1 is the composite: each cell in the colour of its
// top class (the highest index, or the last of style.draw_order; ClassColor),
// white when it has none. Layer c >= 0: class c's colour where bit c is set,
// white elsewhere. In both, INVALID cells are black. Cells are placed as
// style.orientation says; kCameraFarUp: grid row r is image rows
// [(rows - 1 - r) * cell_px, (rows - r) * cell_px), column c image columns
// [c * cell_px, (c + 1) * cell_px) (x_min at the left).
RgbImage RenderBev(const Label& label, int num_classes, int layer, int cell_px,
                   const PanelStyle& style = {});

struct OverlayOptions {
  double alpha = 0.45;  // weight of the class colour
  bool shade_invalid = true;  // blend INVALID ground black with the same alpha
};

// Paints the label back onto the ground in `image` (taken with `camera`): each
// pixel whose ray meets the ego ground plane z = 0 in front of the camera is
// reduced to the ground point's camera-frame (x, z) -- the label's BEV plane --
// and, when that point lies in a cell with a class, blended with the colour of
// the cell's highest-index class. Pixels at or above the horizon are unchanged.
//
// With `view_from_ego` (ground labels: ego / lidar frame) the ground point is
// taken to the ego frame, then by view_from_ego's yaw and x, y to the label's
// view (x, y), whose cell is [i, j] = (x, y); without it (camera labels) the
// camera-frame (x, z) is the plane point.
void OverlayLabel(const Label& label, int num_classes, const Eigen::Matrix3d& intrinsics,
                  const geom::Rigid3& ego_from_camera, const OverlayOptions& options,
                  RgbImage* image, const geom::Rigid3* view_from_ego = nullptr);

// Decodes the camera's JPEG; throws InputError naming it when it is not one or
// its size differs from the model's.
RgbImage DecodeCameraImage(const CameraModel& camera);

// Area-averaged resize to `height_px`, keeping the aspect ratio.
RgbImage ResizeToHeight(const RgbImage& image, int height_px);
// Area-averaged resize so that the width is at most `max_width_px`.
RgbImage ShrinkToWidth(const RgbImage& image, int max_width_px);

// The figure layout, in pixels (all documented so tests and pages can find
// things without reading pixels):
//   title band at the top (kMarginPx + kTitleBandPx), then a caption band of
//   kCaptionBandPx, then the row of panels starting at y = kPanelTopPx:
//   BEV panel i at x = kMarginPx + i * (bev_width + kGapPx), bev_width =
//   cols * cell_px, height rows * cell_px; then the legend column
//   (kLegendWidthPx), then the camera panel (camera image resized to the BEV
//   height). Under the panels a band of kScaleBandPx holds the camera marker
//   (camera views: a red triangle whose apex touches the bottom edge of each
//   BEV panel at x = 0; ground views have the ego car inside the panel
//   instead) and, under panel 0, a 10 m scale bar starting kScaleBarInsetPx right
//   of the panel's left edge, kScaleBarOffsetPx below its bottom edge.
//   Legend entry j (classes in bit order, then INVALID, then "no class", then
//   on ground views the ego car and, with cameras, their fields of view) has a
//   kLegendSwatchPx square swatch at (legend_left, kPanelTopPx + j * kLegendRowPx).
inline constexpr int kMarginPx = 8;
inline constexpr int kTitleBandPx = 20;
inline constexpr int kCaptionBandPx = 18;
inline constexpr int kPanelTopPx = kMarginPx + kTitleBandPx + kCaptionBandPx;
inline constexpr int kGapPx = 10;
inline constexpr int kLegendWidthPx = 180;
inline constexpr int kLegendRowPx = 16;
inline constexpr int kLegendSwatchPx = 12;
inline constexpr int kScaleBandPx = 34;
inline constexpr int kScaleBarInsetPx = 4;
inline constexpr int kScaleBarOffsetPx = 22;
inline constexpr double kScaleBarLengthM = 10.0;
inline constexpr int kDefaultCellPx = 2;
// Ground views with camera images (GroundMarkers::images): thumbnails from
// x = legend.x + kLegendWidthPx + kGapPx, y = kPanelTopPx, 3 a row, kThumbGapPx
// apart, each row (panel height - gaps) / rows high.
inline constexpr int kThumbGapPx = 4;

struct PixelRect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

struct FigureLayout {
  std::vector<PixelRect> bev_panels;
  PixelRect legend;
  PixelRect camera;  // width 0 when the figure has no camera panel
  int width = 0;
  int height = 0;
};

// The layout of a figure with `num_bev_panels` panels of `grid` at `cell_px`,
// with a camera panel of a `camera_width_px` x `camera_height_px` image (0 x 0:
// none).
FigureLayout LayoutFigure(const GridSpec& grid, int cell_px, int num_bev_panels,
                          int camera_width_px, int camera_height_px,
                          PanelOrientation orientation = PanelOrientation::kCameraFarUp);

// A camera drawn on a ground view as its horizontal field of view: two lines
// (kFrustumColor, a third of the panel's longer side long) from the camera's
// position along the rays through the image's left (u = 0) and right
// (u = width) edges, u = fx * x / z + cx on the camera's x-z plane, projected
// onto the ground.
struct CameraFrustum {
  std::string name;
  Eigen::Matrix3d intrinsics = Eigen::Matrix3d::Identity();
  int width_px = 0;
  geom::Rigid3 ego_from_camera = geom::Rigid3::Identity();
};

// What a ground view (ego / lidar frame) draws over its panels: the ego car
// (a red outline, 4.6 m x 1.9 m from 1 m behind the ego origin, the rear axle
// in both datasets, pointed at the front) and the cameras' fields of view.
struct GroundMarkers {
  // Ego points -> the label's view frame (x, y); only yaw and x, y are used.
  // Identity for the ego frame; for the LiDAR frame lidar_from_ego when the
  // dataset is known (else identity: the car is drawn at the LiDAR).
  geom::Rigid3 view_from_ego = geom::Rigid3::Identity();
  std::vector<CameraFrustum> cameras;
  // Optional camera images (with --dataroot): shown as thumbnails, 3 a row,
  // right of the legend, each with the label painted on its ground as
  // OverlayLabel does (at the thumbnail's size), its name in the corner.
  std::vector<CameraModel> images;
  std::vector<std::string> image_names;  // parallel to images
  // The car's legend entry (after "no class", then "camera fields of view"
  // when there are cameras).
  std::string note = "ego car, forward up";
};

struct FigureOptions {
  std::string title;
  LabelFrame frame = LabelFrame::kCamera;  // for the caption
  PanelStyle style;
  // Ground views: the ego car and camera frusta; null: none drawn.
  const GroundMarkers* ground = nullptr;
  // Layers to show side by side (class indices); empty: one composite panel.
  std::vector<int> layers;
  int cell_px = kDefaultCellPx;
  OverlayOptions overlay;
};

// One sample as a figure (see the layout above). `camera` may be null: BEV only
// (ground views always: their label covers all cameras).
// `class_names` are in bit order; their count is the number of classes.
RgbImage RenderFigure(const Label& label, std::span<const std::string> class_names,
                      const FigureOptions& options, const CameraModel* camera);

// Figures side by side, `columns` per row, each in a cell as large as the
// largest tile, top-left aligned, rows filled left to right in the given order.
RgbImage TileImages(std::span<const RgbImage> tiles, int columns);

// An 8-bit RGB PNG of `image` (deterministic bytes).
std::vector<std::uint8_t> EncodeFigurePng(const RgbImage& image);

}  // namespace bev::viewer
