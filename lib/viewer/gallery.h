#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/grid.h"
#include "viewer/label_set.h"
#include "viewer/render.h"
#include "viewer/rgb_image.h"
#include "viewer/stats.h"

namespace bev::viewer {

// A static, self-contained HTML gallery of labels: <dir>/index.html with
// figures/<id>.png (full figures) and thumbs/<id>.png next to it; no network,
// no external script or style, works from file://. The page draws each label
// into a <canvas> from run-length data embedded in the page, so the per-class
// checkboxes repaint every label (colour of the top ENABLED class: the highest
// index, or the last enabled one of the page's draw order), oriented as the
// figures are (PanelOrientation). Every layer of the set gets a checkbox (up to
// 63 and INVALID: cell values travel as two 32-bit halves).
// Once loaded, <body data-images-loaded> is "all" when every <img> decoded,
// else "missing:<n>". Opened with ?selftest=1 the page unticks and re-ticks each
// checkbox, counts canvas pixels of that class's colour before / after / after
// restoring, writes one line per toggle into <pre id="selftest-log">
// ("toggle <bit> before=<n> after=<n> restored=<n> ok|FAIL") and sets
// <body data-selftest> to "pass" or "fail".

struct GalleryEntry {
  std::string name;         // the label's key, e.g. its path under the label folder
  std::string figure_href;  // relative to index.html
  std::string thumb_href;
  // Row-major cell values from row 0 as (low 32 bits, high 32 bits, run
  // length) triples.
  std::vector<std::uint32_t> runs;
};

struct GalleryPage {
  std::string title;
  GridSpec grid;
  std::vector<std::string> class_names;  // bit order; INVALID is the next bit
  PanelStyle style;                      // orientation and composite order
  ClassStats stats;                      // of the whole set
  std::vector<GalleryEntry> entries;     // in page order
};

inline constexpr int kThumbnailWidthPx = 360;

// (low 32 bits, high 32 bits, run length) triples of the row-major cells.
std::vector<std::uint32_t> RunLengthEncode(const Label& label);

// A file stem for the `index`-th entry that is safe on every file system and in
// a URL: the zero-padded index, then `name` with other characters than
// [A-Za-z0-9._-] replaced by '_'. The index keeps stems unique.
std::string GalleryFileId(int index, std::string_view name);

// Writes figures/<id>.png and thumbs/<id>.png (atomically) under `gallery_dir`
// and returns the page entry.
GalleryEntry WriteGalleryFigure(const std::filesystem::path& gallery_dir, int index,
                                const std::string& name, const Label& label,
                                const RgbImage& figure);

std::string GalleryHtml(const GalleryPage& page);
// Writes <gallery_dir>/index.html atomically.
void WriteGalleryPage(const std::filesystem::path& gallery_dir, const GalleryPage& page);

}  // namespace bev::viewer
