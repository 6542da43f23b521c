#include "fusemap/cog_writer.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"
#include "gdalio/gdal_io.h"

namespace bev::fusemap {

namespace {

namespace fs = std::filesystem;

// A temp name beside `path` (core/files.h's, so a rerun recognises and sweeps
// it); GDAL opens it by name.
fs::path TempNameFor(const fs::path& path) {
  fs::path temp;
  ::close(CreateTempFileFor(path, &temp));
  return temp;
}

void RemoveQuietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

}  // namespace

struct CogWriter::State {
  std::unique_ptr<gdalio::RasterWriter> scratch;
  std::vector<float> floats;
  std::vector<std::uint8_t> bytes;
};

CogWriter::CogWriter(fs::path path, CogSpec spec)
    : path_(std::move(path)), spec_(std::move(spec)), state_(std::make_unique<State>()) {
  gdalio::GdalApi& gdal = gdalio::LoadGdal();
  const bool as_float = spec_.band_type == BandType::kFloat32;
  // The scratch file only lives until Finish(): tiled like the COG (so blocks
  // write whole tiles) and cheaply compressed (a city map is GBs of floats).
  gdalio::TiledGeoTiffSpec scratch_spec;
  scratch_spec.width = spec_.grid.width;
  scratch_spec.height = spec_.grid.height;
  scratch_spec.float32 = as_float;
  scratch_spec.tile_px = 512;
  scratch_spec.compress = "ZSTD";
  scratch_spec.zstd_level = "1";
  const fuse::MapGrid& g = spec_.grid;
  scratch_spec.geotransform = {g.x_min_m, g.resolution_m, 0, g.y_max_m, 0, -g.resolution_m};
  scratch_spec.crs_wkt = spec_.crs_wkt;
  scratch_spec.metadata = spec_.metadata;
  const int bands = static_cast<int>(spec_.layer_names.size()) + 1;
  for (int b = 0; b < bands; ++b) {
    const bool count_band = b + 1 == bands;
    gdalio::TiledGeoTiffSpec::Band band;
    band.description = count_band ? "observations" : spec_.layer_names[b];
    band.metadata.emplace_back("LAYER", band.description);
    if (!count_band) {
      band.metadata.emplace_back("BIT", std::to_string(spec_.layer_bits[b]));
      band.metadata.emplace_back("MEANING", as_float ? "fused probability of the layer"
                                                     : "fused probability of the layer x 255");
    } else {
      band.metadata.emplace_back("MEANING", as_float ? "label cells that observed the map cell (not INVALID)"
                                                     : "label cells that observed the map cell (not INVALID), at most 255");
    }
    scratch_spec.bands.push_back(std::move(band));
  }
  scratch_ = TempNameFor(path_);
  try {
    state_->scratch = gdal.CreateTiledGeoTiff(scratch_, scratch_spec);
  } catch (...) {
    RemoveQuietly(scratch_);
    throw;
  }
}

CogWriter::~CogWriter() {
  state_->scratch.reset();
  if (!scratch_.empty()) RemoveQuietly(scratch_);
}

void CogWriter::WriteBlock(const fuse::LogOddsBlock& block) {
  const int rows = block.rows(), cols = block.cols(), layers = block.layers();
  const std::size_t cells = static_cast<std::size_t>(rows) * cols;
  const bool as_float = spec_.band_type == BandType::kFloat32;
  for (int b = 0; b <= layers; ++b) {
    const bool count_band = b == layers;
    if (as_float) state_->floats.resize(cells);
    else state_->bytes.resize(cells);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        const std::size_t at = static_cast<std::size_t>(r) * cols + c;
        if (count_band) {
          const std::uint32_t n = block.count(r, c);
          if (as_float) state_->floats[at] = static_cast<float>(n);
          else state_->bytes[at] = static_cast<std::uint8_t>(std::min<std::uint32_t>(n, 255));
        } else {
          const double p = fuse::Probability(block.log_odds(b, r, c));
          if (as_float) state_->floats[at] = static_cast<float>(p);
          else state_->bytes[at] = static_cast<std::uint8_t>(std::lround(p * 255));
        }
      }
    const void* data = as_float ? static_cast<const void*>(state_->floats.data()) : state_->bytes.data();
    state_->scratch->WriteWindow(b + 1, block.col0(), block.row0(), cols, rows, data);
  }
}

void CogWriter::Finish() {
  state_->scratch->Close();  // flushes the scratch file
  state_->scratch.reset();
  gdalio::CogOptions options;
  options.compress = spec_.compression == Compression::kZstd ? "ZSTD" : "DEFLATE";
  options.block_px = 512;
  const fs::path temp = TempNameFor(path_);
  try {
    gdalio::LoadGdal().CopyToCog(scratch_, temp, options, path_);
  } catch (...) {
    RemoveQuietly(temp);
    throw;
  }
  RemoveQuietly(scratch_);
  scratch_.clear();
  std::error_code error;
  fs::rename(temp, path_, error);
  if (error) {
    RemoveQuietly(temp);
    throw std::runtime_error(path_.string() + ": cannot rename into place: " + error.message());
  }
}

std::string FusedMap::Metadata(const std::string& key) const {
  for (const auto& [k, v] : metadata)
    if (k == key) return v;
  return "";
}

FusedMap ReadFusedMap(const fs::path& path, int max_side_px) {
  RequireRegularFile(path);
  gdalio::GdalApi& gdal = gdalio::LoadGdal();
  const std::unique_ptr<gdalio::RasterReader> ds = gdal.Open(path);
  if (!ds) throw InputError(path, "GDAL cannot read it: " + gdal.LastErrorMessage());
  const int bands = ds->bands();
  const int width = ds->width(), height = ds->height();
  if (bands < 2 || ds->BandDescription(bands) != "observations")
    throw InputError(path, "band " + std::to_string(bands), "description",
                     "not a bevforge fused map (its last band is not 'observations')");
  const std::optional<std::array<double, 6>> geotransform = ds->GeoTransform();
  if (!geotransform) throw InputError(path, "", "geotransform", "not north-up with square cells");
  const std::array<double, 6>& gt = *geotransform;
  if (gt[2] != 0 || gt[4] != 0 || !(gt[1] > 0) || std::abs(gt[1] + gt[5]) > 1e-9 * gt[1])
    throw InputError(path, "", "geotransform", "not north-up with square cells");
  FusedMap map;
  int out_w = width, out_h = height;
  if (max_side_px > 0 && std::max(width, height) > max_side_px) {
    const double scale = static_cast<double>(max_side_px) / std::max(width, height);
    out_w = std::max(1, static_cast<int>(width * scale));
    out_h = std::max(1, static_cast<int>(height * scale));
  }
  map.grid.x_min_m = gt[0];
  map.grid.y_max_m = gt[3];
  map.grid.width = out_w;
  map.grid.height = out_h;
  map.grid.resolution_m = gt[1] * width / out_w;
  map.crs_wkt = ds->ProjectionWkt();
  map.metadata = ds->Metadata();
  const std::size_t cells = static_cast<std::size_t>(out_w) * out_h;
  for (int b = 1; b <= bands; ++b) {
    std::vector<float> plane(cells);
    if (!ds->ReadBand(b, out_w, out_h, plane.data()))
      throw InputError(path, "band " + std::to_string(b), "", "GDAL cannot read it: " + gdal.LastErrorMessage());
    if (b == bands) {
      map.count = std::move(plane);
    } else {
      if (ds->BandIsByte(b))
        for (float& v : plane) v /= 255.0f;
      map.layer_names.push_back(ds->BandDescription(b));
      const std::optional<std::string> bit = ds->BandMetadataItem(b, "BIT");
      map.layer_bits.push_back(bit ? std::atoi(bit->c_str()) : b - 1);
      map.probability.push_back(std::move(plane));
    }
  }
  return map;
}

std::string GdalVersion() { return gdalio::LoadGdal().Version(); }

}  // namespace bev::fusemap
