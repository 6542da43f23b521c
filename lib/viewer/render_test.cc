#include "viewer/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "core/input_error.h"
#include "imageio/jpeg.h"
#include "viewer/palette.h"

namespace bev::viewer {
namespace {

const std::vector<std::string> kNames = {
    "drivable_area", "ped_crossing", "walkway",      "carpark", "car",      "truck",   "bus",
    "trailer",       "construction_vehicle", "pedestrian", "motorcycle", "bicycle", "traffic_cone",
    "barrier"};
constexpr int kNum = 14;                        // nuScenes classes
constexpr std::uint16_t kInvalid = 1u << kNum;  // bit 14
constexpr int kRows = 196;
constexpr int kCols = 200;
constexpr int kCell = kDefaultCellPx;  // 2 px per cell

std::uint16_t Bit(int c) { return static_cast<std::uint16_t>(1u << c); }

// Where the documented layout puts the top-left pixel of cell (row, col) in
// BEV panel `panel` of a figure: far rows at the top, x_min at the left.
int FigureX(int col, int panel = 0) { return kMarginPx + panel * (kCols * kCell + kGapPx) + col * kCell; }
int FigureY(int row) { return kPanelTopPx + (kRows - 1 - row) * kCell; }

TEST(TopClassTest, HighestIndexWins) {
  EXPECT_EQ(TopClass(Bit(0) | Bit(4), kNum), 4);
  EXPECT_EQ(TopClass(Bit(13) | Bit(1), kNum), 13);
  EXPECT_EQ(TopClass(0, kNum), -1);
  EXPECT_EQ(TopClass(kInvalid, kNum), -1);  // INVALID is not a class
}

TEST(RenderBevTest, CellWithClassesZeroAndFourShowsFour) {
  LabelBits label(GridSpec{});
  label.at(10, 20) = Bit(0) | Bit(4);
  label.at(10, 21) = Bit(0);
  const RgbImage bev = RenderBev(label, kNum, -1, kCell);
  ASSERT_EQ(bev.width, 400);
  ASSERT_EQ(bev.height, 392);
  // Row 10 is drawn at image rows (195 - 10) * 2 .. +1.
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      EXPECT_EQ(bev.at(40 + dx, 370 + dy), kClassPalette[4]);
      EXPECT_EQ(bev.at(42 + dx, 370 + dy), kClassPalette[0]);
    }
  EXPECT_EQ(bev.at(44, 370), kEmptyColor);
  EXPECT_EQ(bev.at(40, 368), kEmptyColor);  // row 11 is empty
}

TEST(RenderBevTest, InvalidIsBlackWhateverTheClasses) {
  LabelBits label(GridSpec{});
  label.at(0, 0) = kInvalid | Bit(4) | Bit(0);
  label.at(0, 1) = kInvalid;
  const RgbImage bev = RenderBev(label, kNum, -1, kCell);
  EXPECT_EQ(bev.at(0, 391), kInvalidColor);  // nearest row = bottom of the picture
  EXPECT_EQ(bev.at(2, 391), kInvalidColor);
  EXPECT_EQ(bev.at(4, 391), kEmptyColor);
  // A single-layer view keeps INVALID black too.
  EXPECT_EQ(RenderBev(label, kNum, 4, kCell).at(0, 391), kInvalidColor);
}

TEST(RenderBevTest, SingleLayerShowsOnlyThatClass) {
  LabelBits label(GridSpec{});
  label.at(5, 5) = Bit(0) | Bit(4);
  label.at(5, 6) = Bit(4);
  const RgbImage drivable = RenderBev(label, kNum, 0, 1);
  EXPECT_EQ(drivable.at(5, 190), kClassPalette[0]);  // the car does not hide the road
  EXPECT_EQ(drivable.at(6, 190), kEmptyColor);
}

TEST(RenderFigureTest, FarRowsAppearAtTheTop) {
  // Class 2 only in the 16 farthest rows, class 3 only in the 16 nearest.
  LabelBits label(GridSpec{});
  for (int row = 180; row < kRows; ++row)
    for (int col = 0; col < kCols; ++col) label.at(row, col) = Bit(2);
  for (int row = 0; row < 16; ++row)
    for (int col = 0; col < kCols; ++col) label.at(row, col) = Bit(3);
  const RgbImage figure = RenderFigure(label, kNames, {}, nullptr);
  const int x = kMarginPx + 57;
  for (int y = kPanelTopPx; y < kPanelTopPx + 32; ++y) EXPECT_EQ(figure.at(x, y), kClassPalette[2]);
  for (int y = kPanelTopPx + 392 - 32; y < kPanelTopPx + 392; ++y)
    EXPECT_EQ(figure.at(x, y), kClassPalette[3]);
  EXPECT_EQ(figure.at(x, kPanelTopPx + 196), kEmptyColor);
}

TEST(RenderFigureTest, CellsLandWhereTheLayoutSays) {
  // An asymmetric cell: row 50 (z = 13.5 m), col 150 (x = +12.5 m, right half).
  LabelBits label(GridSpec{});
  label.at(50, 150) = Bit(9);
  label.at(120, 30) = Bit(0) | Bit(4);
  label.at(121, 30) = kInvalid | Bit(6);
  const RgbImage figure = RenderFigure(label, kNames, {}, nullptr);
  EXPECT_EQ(figure.at(FigureX(150), FigureY(50)), kClassPalette[9]);
  EXPECT_EQ(figure.at(FigureX(150) + 1, FigureY(50) + 1), kClassPalette[9]);
  EXPECT_EQ(figure.at(FigureX(150) + 2, FigureY(50)), kEmptyColor);
  // Mirror images of the cell stay empty.
  EXPECT_EQ(figure.at(FigureX(kCols - 1 - 150), FigureY(50)), kEmptyColor);
  EXPECT_EQ(figure.at(FigureX(150), FigureY(kRows - 1 - 50)), kEmptyColor);
  EXPECT_EQ(figure.at(FigureX(30), FigureY(120)), kClassPalette[4]);
  EXPECT_EQ(figure.at(FigureX(30), FigureY(121)), kInvalidColor);
}

TEST(RenderFigureTest, LegendHasASwatchOfEveryClass) {
  const RgbImage figure = RenderFigure(LabelBits(GridSpec{}), kNames, {}, nullptr);
  const int legend_x = kMarginPx + kCols * kCell + kGapPx;  // after one panel
  for (int j = 0; j < kNum + 2; ++j) {
    SCOPED_TRACE("legend row " + std::to_string(j));
    const Rgb expected = j < kNum ? kClassPalette[j] : j == kNum ? kInvalidColor : kEmptyColor;
    const int y = kPanelTopPx + j * kLegendRowPx;
    for (int dy = 0; dy < kLegendSwatchPx; ++dy)
      for (int dx = 0; dx < kLegendSwatchPx; ++dx)
        ASSERT_EQ(figure.at(legend_x + dx, y + dy), expected);
  }
  // Some text (dark pixels) right of each swatch names the class.
  for (int j = 0; j < kNum + 2; ++j) {
    const int y = kPanelTopPx + j * kLegendRowPx;
    int dark = 0;
    for (int dy = 0; dy < kLegendSwatchPx; ++dy)
      for (int dx = kLegendSwatchPx + 4; dx < kLegendWidthPx - 2; ++dx)
        dark += figure.at(legend_x + dx, y + dy).r < 128;
    EXPECT_GT(dark, 5) << "no text in legend row " << j;
  }
}

TEST(RenderFigureTest, LayersSideBySide) {
  LabelBits label(GridSpec{});
  label.at(60, 70) = Bit(0) | Bit(4);
  FigureOptions options;
  options.layers = {4, 0};
  const RgbImage figure = RenderFigure(label, kNames, options, nullptr);
  EXPECT_EQ(figure.at(FigureX(70, 0), FigureY(60)), kClassPalette[4]);
  EXPECT_EQ(figure.at(FigureX(70, 1), FigureY(60)), kClassPalette[0]);
  // The legend moved right of the second panel.
  const int legend_x = kMarginPx + 2 * (kCols * kCell + kGapPx);
  EXPECT_EQ(figure.at(legend_x + 3, kPanelTopPx + 4 * kLegendRowPx + 3), kClassPalette[4]);
  EXPECT_EQ(figure.width, legend_x + kLegendWidthPx + kMarginPx);
}

TEST(RenderFigureTest, CameraMarkerAndScaleBarUnderThePanel) {
  const RgbImage figure = RenderFigure(LabelBits(GridSpec{}), kNames, {}, nullptr);
  const int bottom = kPanelTopPx + kRows * kCell;
  // x = 0 m is 25 m / 0.25 m = 100 cells from the left edge.
  const int camera_x = kMarginPx + 100 * kCell;
  EXPECT_EQ(figure.at(camera_x, bottom + 5), kCameraMarkerColor);
  EXPECT_NE(figure.at(camera_x - 40, bottom + 5), kCameraMarkerColor);
  // 10 m at 0.25 m per cell and 2 px per cell is 80 px.
  const int bar_y = bottom + kScaleBarOffsetPx;
  const int bar_x = kMarginPx + kScaleBarInsetPx;
  EXPECT_EQ(figure.at(bar_x + 1, bar_y), kTextColor);
  EXPECT_EQ(figure.at(bar_x + 79, bar_y), kTextColor);
  EXPECT_EQ(figure.at(bar_x + 40, bar_y - 4), kBackgroundColor);  // no tick mid-bar
  EXPECT_EQ(figure.at(bar_x + 80, bar_y - 4), kTextColor);        // end tick at 10 m
}

// A camera 1.5 m above the ego ground, looking along ego +x: camera z -> ego x,
// camera x -> ego -y, camera y (down) -> ego -z.
CameraModel ForwardCamera(int width, int height, Rgb fill) {
  CameraModel camera;
  camera.intrinsics << 500, 0, 320, 0, 500, 240, 0, 0, 1;
  camera.width_px = width;
  camera.height_px = height;
  Eigen::Matrix3d ego_from_camera_rotation;
  ego_from_camera_rotation << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  camera.ego_from_camera.linear() = ego_from_camera_rotation;
  camera.ego_from_camera.translation() = Eigen::Vector3d(0, 0, 1.5);
  const std::vector<std::uint8_t> rgb(static_cast<std::size_t>(width) * height * 3, fill.r);
  camera.jpeg_bytes = imageio::EncodeJpegRgb(rgb, width, height, 95);
  camera.jpeg_source = "synthetic.jpg";
  return camera;
}

Rgb Blended(Rgb base, Rgb color, double alpha) {
  auto mix = [alpha](int a, int b) {
    return static_cast<std::uint8_t>(std::lround((1 - alpha) * a + alpha * b));
  };
  return {mix(base.r, color.r), mix(base.g, color.g), mix(base.b, color.b)};
}

void SetBlock(LabelBits* label, int row0, int row1, int col0, int col1, std::uint16_t bits) {
  for (int row = row0; row < row1; ++row)
    for (int col = col0; col < col1; ++col) label->at(row, col) = bits;
}

TEST(OverlayLabelTest, GroundCellProjectsToTheExpectedRow) {
  const Rgb grey{100, 100, 100};
  const CameraModel camera = ForwardCamera(640, 480, grey);
  LabelBits label(GridSpec{});
  // z = 10 m, x = 0: rows 34..38 (z 9.5..10.75), cols 98..101 (x -0.5..0.5).
  SetBlock(&label, 34, 39, 98, 102, Bit(0) | Bit(4));
  // z = 15 m: rows 54..57 (z 14.5..15.5), same columns.
  SetBlock(&label, 54, 58, 98, 102, Bit(9));
  // x = +5 m at z = 10 m: cols 118..121 (x 4.5..5.5).
  SetBlock(&label, 34, 39, 118, 122, Bit(6));
  RgbImage image(640, 480, grey);
  OverlayLabel(label, kNum, camera.intrinsics, camera.ego_from_camera, {}, &image);
  // v = cy + f * h / z: 240 + 500 * 1.5 / 10 = 315 and 240 + 750 / 15 = 290.
  EXPECT_EQ(image.at(320, 315), Blended(grey, kClassPalette[4], 0.45));
  EXPECT_EQ(image.at(320, 290), Blended(grey, kClassPalette[9], 0.45));
  // u = cx + f * x / z = 320 + 500 * 5 / 10 = 570 (right of centre, not mirrored).
  EXPECT_EQ(image.at(570, 315), Blended(grey, kClassPalette[6], 0.45));
  EXPECT_EQ(image.at(70, 315), grey);
  // z = 12.5 m (v = 300) has no class; the sky (v < 240) is never touched.
  EXPECT_EQ(image.at(320, 300), grey);
  EXPECT_EQ(image.at(320, 100), grey);
  EXPECT_EQ(image.at(320, 240), grey);  // the horizon row itself: ray parallel to the ground
}

TEST(OverlayLabelTest, InvalidGroundIsShadedOnlyWhenAsked) {
  const Rgb grey{100, 100, 100};
  const CameraModel camera = ForwardCamera(640, 480, grey);
  LabelBits label(GridSpec{});
  SetBlock(&label, 34, 39, 98, 102, kInvalid | Bit(4));
  RgbImage shaded(640, 480, grey);
  OverlayLabel(label, kNum, camera.intrinsics, camera.ego_from_camera, {}, &shaded);
  EXPECT_EQ(shaded.at(320, 315), Blended(grey, kInvalidColor, 0.45));
  RgbImage plain(640, 480, grey);
  OverlayLabel(label, kNum, camera.intrinsics, camera.ego_from_camera,
               {.alpha = 0.45, .shade_invalid = false}, &plain);
  EXPECT_EQ(plain.at(320, 315), grey);
}

TEST(RenderFigureTest, CameraPanelIsTheOverlaidImageAtBevHeight) {
  const Rgb grey{100, 100, 100};
  const CameraModel camera = ForwardCamera(640, 480, grey);
  LabelBits label(GridSpec{});
  SetBlock(&label, 34, 39, 90, 110, Bit(4));  // z 9.5..10.75, x -2.5..2.5
  const RgbImage figure = RenderFigure(label, kNames, {}, &camera);
  const int camera_x = kMarginPx + kCols * kCell + kGapPx + kLegendWidthPx + kGapPx;
  const int width = static_cast<int>(std::lround(640.0 * 392 / 480));  // 523
  EXPECT_EQ(figure.width, camera_x + width + kMarginPx);
  const double scale = 392.0 / 480;
  const Rgb expected = Blended(grey, kClassPalette[4], 0.45);
  const Rgb got = figure.at(camera_x + static_cast<int>(320 * scale),
                            kPanelTopPx + static_cast<int>(314 * scale));
  // JPEG and area resampling move a flat colour by a few levels at most.
  EXPECT_NEAR(got.r, expected.r, 4);
  EXPECT_NEAR(got.g, expected.g, 4);
  EXPECT_NEAR(got.b, expected.b, 4);
  const Rgb sky = figure.at(camera_x + static_cast<int>(320 * scale), kPanelTopPx + 50);
  EXPECT_NEAR(sky.r, grey.r, 4);
  EXPECT_NEAR(sky.b, grey.b, 4);
}

TEST(DecodeCameraImageTest, SizeMismatchAndGarbageAreInputErrors) {
  CameraModel camera = ForwardCamera(64, 48, {80, 80, 80});
  camera.width_px = 1600;
  try {
    DecodeCameraImage(camera);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("synthetic.jpg"), std::string::npos) << e.what();
  }
  camera.width_px = 64;
  EXPECT_EQ(DecodeCameraImage(camera).width, 64);
  camera.jpeg_bytes = {1, 2, 3, 4, 5};
  EXPECT_THROW(DecodeCameraImage(camera), InputError);
}

TEST(TileImagesTest, TilesGoLeftToRightThenDown) {
  const std::vector<RgbImage> tiles = {RgbImage(10, 8, {255, 0, 0}), RgbImage(6, 5, {0, 255, 0}),
                                       RgbImage(10, 8, {0, 0, 255})};
  const RgbImage sheet = TileImages(tiles, 2);
  EXPECT_EQ(sheet.width, 2 * 10 + kGapPx);
  EXPECT_EQ(sheet.height, 2 * 8 + kGapPx);
  EXPECT_EQ(sheet.at(0, 0), (Rgb{255, 0, 0}));
  EXPECT_EQ(sheet.at(10 + kGapPx, 0), (Rgb{0, 255, 0}));
  EXPECT_EQ(sheet.at(10 + kGapPx + 7, 0), kBackgroundColor);  // tile 1 is narrower
  EXPECT_EQ(sheet.at(0, 8 + kGapPx), (Rgb{0, 0, 255}));
}

TEST(ResizeTest, KeepsAspectAndFlatColour) {
  const RgbImage image(1600, 900, {10, 200, 30});
  const RgbImage small = ResizeToHeight(image, 392);
  EXPECT_EQ(small.width, 697);  // round(1600 * 392 / 900) = round(696.9)
  EXPECT_EQ(small.height, 392);
  EXPECT_EQ(small.at(300, 200), (Rgb{10, 200, 30}));
  EXPECT_EQ(ShrinkToWidth(image, 360).height, 203);  // round(900 * 360 / 1600) = round(202.5)
}

}  // namespace
}  // namespace bev::viewer
