#include "viewer/gallery.h"

#include <gtest/gtest.h>

#include <string>

#include "core/files.h"
#include "imageio/png.h"
#include "testing/testing.h"

namespace bev::viewer {
namespace {

TEST(RunLengthEncodeTest, HandCountedRuns) {
  Label label(GridSpec{0, 0, 1, 2, 3});  // 6 cells, row-major
  label.at(0, 1) = 5;
  label.at(0, 2) = 5;
  label.at(1, 0) = 5;
  label.at(1, 2) = 16384;
  EXPECT_EQ(RunLengthEncode(label), (std::vector<std::uint32_t>{0, 0, 1, 5, 0, 3, 0, 0, 1, 16384, 0, 1}));
}

TEST(GalleryFileIdTest, SafeAndUnique) {
  EXPECT_EQ(GalleryFileId(3, "train/log a/cam_1"), "0003_train_log_a_cam_1");
  EXPECT_NE(GalleryFileId(0, "a/b"), GalleryFileId(1, "a_b"));
}

TEST(GalleryTest, WritesFiguresThumbnailsAndASelfContainedPage) {
  const std::filesystem::path dir = testing::MakeTempDir("viewer-gallery");
  Label label(GridSpec{});
  label.at(0, 0) = 1u << 4;
  const RgbImage figure(800, 450, {10, 20, 30});
  GalleryPage page;
  page.title = "labels <test>";
  page.grid = GridSpec{};
  page.class_names = {"a", "b", "c", "d", "car"};
  page.stats.labels = 1;
  page.stats.total_cells = 4;
  page.stats.visible_cells = 2;
  page.stats.positive = {0, 0, 0, 0, 1};
  page.entries.push_back(WriteGalleryFigure(dir, 0, "x/y", label, figure));
  WriteGalleryPage(dir, page);

  const imageio::Image full = imageio::ReadPng(dir / "figures/0000_x_y.png");
  EXPECT_EQ(full.width, 800);
  EXPECT_EQ(full.channels, 3);
  const imageio::Image thumb = imageio::ReadPng(dir / "thumbs/0000_x_y.png");
  EXPECT_EQ(thumb.width, kThumbnailWidthPx);
  EXPECT_EQ(thumb.height, 203);  // round(450 * 360 / 800) = round(202.5)

  const std::string html = ReadFileText(dir / "index.html");
  EXPECT_NE(html.find("labels &lt;test&gt;"), std::string::npos);
  EXPECT_NE(html.find("src=\"thumbs/0000_x_y.png\""), std::string::npos);
  EXPECT_NE(html.find("href=\"figures/0000_x_y.png\""), std::string::npos);
  for (int bit = 0; bit <= 5; ++bit)
    EXPECT_NE(html.find("id=\"toggle-" + std::to_string(bit) + "\""), std::string::npos) << bit;
  EXPECT_EQ(html.find("id=\"toggle-6\""), std::string::npos);
  EXPECT_NE(html.find("50.000%"), std::string::npos);  // car: 1 of 2 visible cells
  // Self-contained: nothing is fetched from elsewhere.
  EXPECT_EQ(html.find("http"), std::string::npos);
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  // The runs of the label as (low, high, length): cell 0 = 16 (car), then 39 199 empty cells.
  EXPECT_NE(html.find("[[16,0,1,0,0,39199]]"), std::string::npos);
}

}  // namespace
}  // namespace bev::viewer

namespace bev::viewer {
namespace {

TEST(RunLengthEncodeTest, WideValuesSplitIntoLowAndHighHalves) {
  Label label(GridSpec{0, 0, 1, 1, 2});
  label.at(0, 0) = (std::uint64_t{1} << 40) | 3;  // high half 2^8 = 256, low 3
  EXPECT_EQ(RunLengthEncode(label), (std::vector<std::uint32_t>{3, 256, 1, 0, 0, 1}));
}

}  // namespace
}  // namespace bev::viewer
