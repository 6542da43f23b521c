#include "viewer/gallery.h"

#include <cstdio>
#include <nlohmann/json.hpp>

#include "core/files.h"
#include "viewer/palette.h"
#include "viewer/render.h"

namespace bev::viewer {
namespace {

std::string EscapeHtml(std::string_view text) {
  std::string out;
  for (const char ch : text) {
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += ch;
    }
  }
  return out;
}

std::string CssColor(Rgb c) {
  return "rgb(" + std::to_string(c.r) + "," + std::to_string(c.g) + "," + std::to_string(c.b) + ")";
}

std::string Percent(double fraction) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3f%%", 100.0 * fraction);
  return buffer;
}

// JSON inside <script>: '<' only occurs inside strings, where \u003c is the
// same character, so no "</script>" can end the element early.
std::string ScriptSafeJson(const nlohmann::json& value) {
  const std::string text = value.dump();
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    if (ch == '<')
      out += "\\u003c";
    else
      out += ch;
  }
  return out;
}

// The page's script. It mirrors RenderBev's colour rule (top class of the draw
// order, INVALID black, cells placed by the orientation) restricted to the
// ticked classes.
constexpr const char* kScript = R"JS(
"use strict";
const DATA = JSON.parse(document.getElementById("gallery-data").textContent);
const ROWS = DATA.rows, COLS = DATA.cols, NUM_CLASSES = DATA.num_classes;
const INVALID_BIT = NUM_CLASSES;
// Screen size of a canvas: "y_up" (forward = +y) draws rows across.
const ORIENT = DATA.orientation;
const WIDTH = ORIENT === "y_up" ? ROWS : COLS, HEIGHT = ORIENT === "y_up" ? COLS : ROWS;
// Stacking order of the composite, bottom first.
const ORDER = DATA.order;

function decode(runs) {
  const low = new Uint32Array(ROWS * COLS), high = new Uint32Array(ROWS * COLS);
  let at = 0;
  for (let i = 0; i + 2 < runs.length; i += 3) {
    low.fill(runs[i], at, at + runs[i + 2]);
    high.fill(runs[i + 1], at, at + runs[i + 2]);
    at += runs[i + 2];
  }
  return {low, high};
}
const LABELS = DATA.labels.map(decode);

function enabledBits() {
  const enabled = [];
  for (let bit = 0; bit <= INVALID_BIT; ++bit)
    enabled.push(document.getElementById("toggle-" + bit).checked);
  return enabled;
}

function hasBit(low, high, bit) {
  return bit < 32 ? (low >>> bit) & 1 : (high >>> (bit - 32)) & 1;
}

function colourOf(low, high, enabled) {
  if (enabled[INVALID_BIT] && hasBit(low, high, INVALID_BIT)) return DATA.invalid;
  for (let k = ORDER.length - 1; k >= 0; --k) {
    const c = ORDER[k];
    if (enabled[c] && hasBit(low, high, c)) return DATA.palette[c];
  }
  return DATA.empty;
}

// The screen pixel of cell (row, col), as RenderBev places it.
function screenAt(row, col) {
  if (ORIENT === "x_up") return [COLS - 1 - col, ROWS - 1 - row];
  if (ORIENT === "y_up") return [row, COLS - 1 - col];
  return [col, ROWS - 1 - row];  // camera: far at the top
}

function draw(canvas, label, enabled) {
  const context = canvas.getContext("2d");
  const image = context.createImageData(WIDTH, HEIGHT);
  for (let row = 0; row < ROWS; ++row) {
    for (let col = 0; col < COLS; ++col) {
      const i = row * COLS + col;
      const rgb = colourOf(label.low[i], label.high[i], enabled);
      const [x, y] = screenAt(row, col);
      const at = 4 * (y * WIDTH + x);
      image.data[at] = rgb[0];
      image.data[at + 1] = rgb[1];
      image.data[at + 2] = rgb[2];
      image.data[at + 3] = 255;
    }
  }
  context.putImageData(image, 0, 0);
}

function redraw() {
  const enabled = enabledBits();
  document.querySelectorAll("canvas.bev").forEach(canvas => {
    draw(canvas, LABELS[Number(canvas.dataset.index)], enabled);
  });
}

function countColour(rgb) {
  let count = 0;
  document.querySelectorAll("canvas.bev").forEach(canvas => {
    const pixels = canvas.getContext("2d").getImageData(0, 0, WIDTH, HEIGHT).data;
    for (let i = 0; i < pixels.length; i += 4)
      if (pixels[i] === rgb[0] && pixels[i + 1] === rgb[1] && pixels[i + 2] === rgb[2]) ++count;
  });
  return count;
}

function selfTest() {
  const lines = [];
  let ok = true, changed = 0;
  for (let bit = 0; bit <= INVALID_BIT; ++bit) {
    const box = document.getElementById("toggle-" + bit);
    const rgb = bit === INVALID_BIT ? DATA.invalid : DATA.palette[bit];
    const before = countColour(rgb);
    box.click();
    const after = countColour(rgb);
    box.click();
    const restored = countColour(rgb);
    const pass = box.checked && after === 0 && restored === before;
    if (before > 0) ++changed;
    ok = ok && pass;
    lines.push("toggle " + bit + " before=" + before + " after=" + after + " restored=" +
               restored + " " + (pass ? "ok" : "FAIL"));
  }
  ok = ok && changed > 0;
  document.getElementById("selftest-log").textContent = lines.join("\n");
  document.body.dataset.selftest = ok ? "pass" : "fail";
}

for (let bit = 0; bit <= INVALID_BIT; ++bit)
  document.getElementById("toggle-" + bit).addEventListener("change", redraw);
redraw();

window.addEventListener("load", () => {
  const images = Array.from(document.images);
  const missing = images.filter(img => !(img.complete && img.naturalWidth > 0)).length;
  document.body.dataset.imagesLoaded = missing === 0 ? "all" : "missing:" + missing;
  if (new URLSearchParams(window.location.search).get("selftest") === "1") selfTest();
});
)JS";

constexpr const char* kStyle = R"CSS(
body { font-family: sans-serif; margin: 16px; background: #e8e8e8; color: #141414; }
table { border-collapse: collapse; margin-bottom: 12px; }
td, th { padding: 2px 10px; text-align: right; border-bottom: 1px solid #ccc; }
td.name, th.name { text-align: left; }
.swatch { display: inline-block; width: 12px; height: 12px; border: 1px solid #666;
          vertical-align: middle; margin-right: 4px; }
#toggles label { display: inline-block; margin: 2px 10px 2px 0; white-space: nowrap; }
#cards { display: flex; flex-wrap: wrap; gap: 12px; }
.card { background: #fff; padding: 6px; border: 1px solid #bbb; }
.card img { display: block; max-width: 360px; }
canvas.bev { display: block; margin-top: 4px; width: 300px; height: auto; image-rendering: pixelated; }
.card .name { font-size: 12px; word-break: break-all; max-width: 360px; }
)CSS";

}  // namespace

std::vector<std::uint32_t> RunLengthEncode(const Label& label) {
  std::vector<std::uint32_t> runs;
  const std::uint64_t* values = label.data();
  for (std::size_t i = 0; i < label.size();) {
    std::size_t end = i + 1;
    while (end < label.size() && values[end] == values[i]) ++end;
    runs.push_back(static_cast<std::uint32_t>(values[i] & 0xffffffffu));
    runs.push_back(static_cast<std::uint32_t>(values[i] >> 32));
    runs.push_back(static_cast<std::uint32_t>(end - i));
    i = end;
  }
  return runs;
}

std::string GalleryFileId(int index, std::string_view name) {
  char prefix[16];
  std::snprintf(prefix, sizeof prefix, "%04d_", index);
  std::string id = prefix;
  for (const char ch : name) {
    const bool safe = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                      (ch >= '0' && ch <= '9') || ch == '.' || ch == '_' || ch == '-';
    id += safe ? ch : '_';
  }
  return id;
}

GalleryEntry WriteGalleryFigure(const std::filesystem::path& gallery_dir, int index,
                                const std::string& name, const Label& label,
                                const RgbImage& figure) {
  const std::string id = GalleryFileId(index, name);
  GalleryEntry entry;
  entry.name = name;
  entry.figure_href = "figures/" + id + ".png";
  entry.thumb_href = "thumbs/" + id + ".png";
  entry.runs = RunLengthEncode(label);
  WriteFileAtomic(gallery_dir / entry.figure_href, EncodeFigurePng(figure));
  WriteFileAtomic(gallery_dir / entry.thumb_href,
                  EncodeFigurePng(ShrinkToWidth(figure, kThumbnailWidthPx)));
  return entry;
}

std::string GalleryHtml(const GalleryPage& page) {
  const int num_classes = static_cast<int>(page.class_names.size());
  nlohmann::json data;
  data["rows"] = page.grid.rows;
  data["cols"] = page.grid.cols;
  data["num_classes"] = num_classes;
  switch (page.style.orientation) {
    case PanelOrientation::kCameraFarUp: data["orientation"] = "camera"; break;
    case PanelOrientation::kForwardX: data["orientation"] = "x_up"; break;
    case PanelOrientation::kForwardY: data["orientation"] = "y_up"; break;
  }
  std::vector<int> order = page.style.draw_order;
  if (order.empty())
    for (int c = 0; c < num_classes; ++c) order.push_back(c);
  data["order"] = order;
  data["palette"] = nlohmann::json::array();
  for (int c = 0; c < num_classes; ++c) {
    const Rgb color = ClassColor(c);
    data["palette"].push_back({color.r, color.g, color.b});
  }
  data["invalid"] = {kInvalidColor.r, kInvalidColor.g, kInvalidColor.b};
  data["empty"] = {kEmptyColor.r, kEmptyColor.g, kEmptyColor.b};
  data["labels"] = nlohmann::json::array();
  for (const GalleryEntry& entry : page.entries) data["labels"].push_back(entry.runs);

  std::string html;
  html += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
  html += "<title>" + EscapeHtml(page.title) + "</title>\n<style>" + kStyle + "</style>\n";
  html += "</head>\n<body data-images-loaded=\"pending\" data-selftest=\"not-run\">\n";
  html += "<h1>" + EscapeHtml(page.title) + "</h1>\n";

  html += "<section id=\"stats\">\n<h2>Classes in this set</h2>\n<p>" +
          std::to_string(page.stats.labels) + " labels, " +
          std::to_string(page.stats.visible_cells) + " of " +
          std::to_string(page.stats.total_cells) + " cells visible (" +
          Percent(page.stats.VisibleFraction()) +
          "). Fractions are over visible cells; a cell may be in several classes.</p>\n";
  html += "<table>\n<tr><th>bit</th><th class=\"name\">class</th><th>cells</th>"
          "<th>fraction of visible</th></tr>\n";
  for (int c = 0; c < num_classes; ++c) {
    const std::uint64_t cells = c < static_cast<int>(page.stats.positive.size())
                                    ? page.stats.positive[static_cast<std::size_t>(c)]
                                    : 0;
    html += "<tr class=\"class-row\" data-bit=\"" + std::to_string(c) + "\"><td>" +
            std::to_string(c) + "</td><td class=\"name\"><span class=\"swatch\" style=\"background:" +
            CssColor(ClassColor(c)) + "\"></span>" + EscapeHtml(page.class_names[c]) +
            "</td><td>" + std::to_string(cells) + "</td><td class=\"fraction\">" +
            (page.stats.visible_cells > 0 ? Percent(page.stats.ClassFraction(static_cast<std::size_t>(c))) : "-") +
            "</td></tr>\n";
  }
  html += "</table>\n</section>\n";

  html += "<section id=\"toggles\">\n<h2>Layers</h2>\n";
  for (int bit = 0; bit <= num_classes; ++bit) {
    const bool invalid = bit == num_classes;
    html += "<label><input type=\"checkbox\" id=\"toggle-" + std::to_string(bit) +
            "\" checked><span class=\"swatch\" style=\"background:" +
            CssColor(invalid ? kInvalidColor : ClassColor(bit)) + "\"></span>" +
            EscapeHtml(invalid ? "INVALID" : page.class_names[bit]) + "</label>\n";
  }
  html += "</section>\n";

  html += "<section id=\"cards\">\n";
  for (std::size_t i = 0; i < page.entries.size(); ++i) {
    const GalleryEntry& entry = page.entries[i];
    const std::string href = EscapeHtml(entry.figure_href);
    html += "<div class=\"card\"><a href=\"" + href + "\"><img src=\"" +
            EscapeHtml(entry.thumb_href) + "\" alt=\"" + EscapeHtml(entry.name) +
            "\"></a><a href=\"" + href + "\"><canvas class=\"bev\" data-index=\"" +
            std::to_string(i) + "\" width=\"" +
            std::to_string(PanelWidthCells(page.grid, page.style.orientation)) + "\" height=\"" +
            std::to_string(PanelHeightCells(page.grid, page.style.orientation)) + "\"></canvas></a><div class=\"name\">" +
            EscapeHtml(entry.name) + "</div></div>\n";
  }
  html += "</section>\n<pre id=\"selftest-log\"></pre>\n";
  html += "<script type=\"application/json\" id=\"gallery-data\">" + ScriptSafeJson(data) +
          "</script>\n";
  html += std::string("<script>") + kScript + "</script>\n</body>\n</html>\n";
  return html;
}

void WriteGalleryPage(const std::filesystem::path& gallery_dir, const GalleryPage& page) {
  WriteFileAtomic(gallery_dir / "index.html", GalleryHtml(page));
}

}  // namespace bev::viewer
