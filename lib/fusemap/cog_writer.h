#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "fuse/log_odds.h"

namespace bev::fusemap {

enum class BandType { kFloat32, kUInt8 };  // probability as float32, or round(255 p)
enum class Compression { kDeflate, kZstd };

// What one fused GeoTIFF holds. Bands 1..L: the layers' probability, band
// L + 1: how many label cells observed each map cell (float32 exact counts;
// uint8 saturates at 255). Every band has its layer name as description and
// LAYER / BIT metadata; the dataset's metadata carries `metadata`.
struct CogSpec {
  fuse::MapGrid grid;
  std::string crs_wkt;
  std::vector<std::string> layer_names;
  std::vector<int> layer_bits;  // each layer's bit in the labels
  BandType band_type = BandType::kFloat32;
  Compression compression = Compression::kDeflate;
  std::vector<std::pair<std::string, std::string>> metadata;
};

// Writes one Cloud-Optimized GeoTIFF through GDAL without ever holding the
// whole map: blocks go into a tiled scratch GeoTIFF (a temp name beside the
// output), then Finish() has GDAL's COG driver copy it, with internal 512 px
// tiles, overviews (average) and DEFLATE/ZSTD, to another temp name and
// renames that to `path`. So `path` is absent or complete, even after kill -9
// (the temp names are core/files.h's, which a rerun sweeps). Destroyed before
// Finish(), the temp files are removed. Throws std::runtime_error with GDAL's
// message on a GDAL failure. GDAL is reached through gdalio's module, loaded
// on first use (gdalio/gdal_io.h): here, ReadFusedMap, GdalVersion and
// CrsFor throw gdalio::GdalModuleError when it cannot be loaded.
class CogWriter {
 public:
  CogWriter(std::filesystem::path path, CogSpec spec);
  ~CogWriter();
  CogWriter(const CogWriter&) = delete;
  CogWriter& operator=(const CogWriter&) = delete;

  // The block's probabilities and counts (its place in the grid from the block).
  void WriteBlock(const fuse::LogOddsBlock& block);
  void Finish();

 private:
  struct State;
  std::filesystem::path path_;
  CogSpec spec_;
  std::filesystem::path scratch_;
  std::unique_ptr<State> state_;
};

// What `bevforge view` needs from a fused GeoTIFF, read through GDAL: the
// grid (from the geotransform), the layer names and planes as probabilities
// in [0, 1] (row-major, row 0 north), the count plane, and the metadata.
// `max_side_px` > 0 reads a decimated copy (GDAL picks overviews) whose longer
// side is at most that; the grid's resolution then grows to match.
struct FusedMap {
  fuse::MapGrid grid;
  std::string crs_wkt;
  std::vector<std::string> layer_names;
  std::vector<int> layer_bits;  // the bands' BIT metadata (palette colour)
  std::vector<std::vector<float>> probability;  // [layer][row * width + col]
  std::vector<float> count;
  std::vector<std::pair<std::string, std::string>> metadata;
  std::string Metadata(const std::string& key) const;
};
// Throws InputError naming the file when GDAL cannot open it or it is not a
// fused map (no observation band, or a geotransform that is not north-up).
FusedMap ReadFusedMap(const std::filesystem::path& path, int max_side_px = 0);

// GDAL's version string, for fuse.json.
std::string GdalVersion();

}  // namespace bev::fusemap
