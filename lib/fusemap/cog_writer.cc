#include "fusemap/cog_writer.h"

#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <gdal_version.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

#include "core/files.h"
#include "core/input_error.h"

namespace bev::fusemap {

namespace {

namespace fs = std::filesystem;

void InitGdal() {
  static std::once_flag once;
  std::call_once(once, [] {
    GDALAllRegister();
    // Errors come back as exceptions carrying GDAL's message; nothing is
    // printed behind the caller's back.
    CPLSetErrorHandler(CPLQuietErrorHandler);
    // GDAL's block cache is bounded, so a city map streams through it.
    GDALSetCacheMax64(256ll << 20);
    // No GDALDestroy at exit: libgdal runs it itself when it is unloaded, and
    // from an atexit handler it would free what thread-local destructors have
    // already freed.
  });
}

[[noreturn]] void ThrowGdal(const std::string& what, const fs::path& path) {
  throw std::runtime_error(path.string() + ": " + what + ": " + CPLGetLastErrorMsg());
}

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
  GDALDatasetH scratch = nullptr;
  std::vector<float> floats;
  std::vector<std::uint8_t> bytes;
};

CogWriter::CogWriter(fs::path path, CogSpec spec)
    : path_(std::move(path)), spec_(std::move(spec)), state_(std::make_unique<State>()) {
  InitGdal();
  GDALDriverH gtiff = GDALGetDriverByName("GTiff");
  if (!gtiff) ThrowGdal("GDAL has no GTiff driver", path_);
  scratch_ = TempNameFor(path_);
  // The scratch file only lives until Finish(): tiled like the COG (so blocks
  // write whole tiles) and cheaply compressed (a city map is GBs of floats).
  char** options = nullptr;
  options = CSLSetNameValue(options, "TILED", "YES");
  options = CSLSetNameValue(options, "BLOCKXSIZE", "512");
  options = CSLSetNameValue(options, "BLOCKYSIZE", "512");
  options = CSLSetNameValue(options, "COMPRESS", "ZSTD");
  options = CSLSetNameValue(options, "ZSTD_LEVEL", "1");
  options = CSLSetNameValue(options, "BIGTIFF", "IF_SAFER");
  const int bands = static_cast<int>(spec_.layer_names.size()) + 1;
  state_->scratch = GDALCreate(gtiff, scratch_.c_str(), spec_.grid.width, spec_.grid.height, bands,
                               spec_.band_type == BandType::kFloat32 ? GDT_Float32 : GDT_Byte, options);
  CSLDestroy(options);
  if (!state_->scratch) {
    RemoveQuietly(scratch_);
    ThrowGdal("cannot create the scratch GeoTIFF", scratch_);
  }
  const fuse::MapGrid& g = spec_.grid;
  double geotransform[6] = {g.x_min_m, g.resolution_m, 0, g.y_max_m, 0, -g.resolution_m};
  GDALSetGeoTransform(state_->scratch, geotransform);
  if (GDALSetProjection(state_->scratch, spec_.crs_wkt.c_str()) != CE_None)
    ThrowGdal("cannot set the CRS", scratch_);
  for (const auto& [key, value] : spec_.metadata)
    GDALSetMetadataItem(state_->scratch, key.c_str(), value.c_str(), nullptr);
  for (int b = 0; b < bands; ++b) {
    GDALRasterBandH band = GDALGetRasterBand(state_->scratch, b + 1);
    const bool count_band = b + 1 == bands;
    const std::string name = count_band ? "observations" : spec_.layer_names[b];
    GDALSetDescription(band, name.c_str());
    GDALSetMetadataItem(band, "LAYER", name.c_str(), nullptr);
    if (!count_band) {
      GDALSetMetadataItem(band, "BIT", std::to_string(spec_.layer_bits[b]).c_str(), nullptr);
      GDALSetMetadataItem(band, "MEANING",
                          spec_.band_type == BandType::kFloat32 ? "fused probability of the layer"
                                                                : "fused probability of the layer x 255",
                          nullptr);
    } else {
      GDALSetMetadataItem(band, "MEANING",
                          spec_.band_type == BandType::kFloat32
                              ? "label cells that observed the map cell (not INVALID)"
                              : "label cells that observed the map cell (not INVALID), at most 255",
                          nullptr);
    }
  }
}

CogWriter::~CogWriter() {
  if (state_->scratch) GDALClose(state_->scratch);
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
    GDALRasterBandH band = GDALGetRasterBand(state_->scratch, b + 1);
    void* data = as_float ? static_cast<void*>(state_->floats.data()) : state_->bytes.data();
    if (GDALRasterIO(band, GF_Write, block.col0(), block.row0(), cols, rows, data, cols, rows,
                     as_float ? GDT_Float32 : GDT_Byte, 0, 0) != CE_None)
      ThrowGdal("cannot write a block", scratch_);
  }
}

void CogWriter::Finish() {
  GDALClose(state_->scratch);  // flushes the scratch file
  state_->scratch = nullptr;
  GDALDatasetH source = GDALOpen(scratch_.c_str(), GA_ReadOnly);
  if (!source) ThrowGdal("cannot reopen the scratch GeoTIFF", scratch_);
  GDALDriverH cog = GDALGetDriverByName("COG");
  if (!cog) {
    GDALClose(source);
    ThrowGdal("GDAL has no COG driver (GDAL >= 3.1 needed)", path_);
  }
  char** options = nullptr;
  options = CSLSetNameValue(options, "COMPRESS", spec_.compression == Compression::kZstd ? "ZSTD" : "DEFLATE");
  options = CSLSetNameValue(options, "PREDICTOR", "YES");
  options = CSLSetNameValue(options, "BLOCKSIZE", "512");
  options = CSLSetNameValue(options, "OVERVIEWS", "IGNORE_EXISTING");
  options = CSLSetNameValue(options, "RESAMPLING", "AVERAGE");
  options = CSLSetNameValue(options, "BIGTIFF", "IF_SAFER");
  options = CSLSetNameValue(options, "NUM_THREADS", "1");
  const fs::path temp = TempNameFor(path_);
  GDALDatasetH out = GDALCreateCopy(cog, temp.c_str(), source, FALSE, options, nullptr, nullptr);
  CSLDestroy(options);
  GDALClose(source);
  if (!out) {
    RemoveQuietly(temp);
    ThrowGdal("GDAL's COG driver failed", path_);
  }
  GDALClose(out);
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
  InitGdal();
  RequireRegularFile(path);
  GDALDatasetH ds = GDALOpen(path.c_str(), GA_ReadOnly);
  if (!ds) throw InputError(path, std::string("GDAL cannot read it: ") + CPLGetLastErrorMsg());
  struct Closer {
    GDALDatasetH ds;
    ~Closer() { GDALClose(ds); }
  } closer{ds};
  const int bands = GDALGetRasterCount(ds);
  const int width = GDALGetRasterXSize(ds), height = GDALGetRasterYSize(ds);
  double gt[6];
  if (bands < 2 || std::string(GDALGetDescription(GDALGetRasterBand(ds, bands))) != "observations")
    throw InputError(path, "band " + std::to_string(bands), "description",
                     "not a bevforge fused map (its last band is not 'observations')");
  if (GDALGetGeoTransform(ds, gt) != CE_None || gt[2] != 0 || gt[4] != 0 || !(gt[1] > 0) ||
      std::abs(gt[1] + gt[5]) > 1e-9 * gt[1])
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
  if (const char* wkt = GDALGetProjectionRef(ds)) map.crs_wkt = wkt;
  if (char** md = GDALGetMetadata(ds, nullptr))
    for (char** item = md; *item; ++item) {
      char* key = nullptr;
      const char* value = CPLParseNameValue(*item, &key);
      if (key && value) map.metadata.emplace_back(key, value);
      CPLFree(key);
    }
  const std::size_t cells = static_cast<std::size_t>(out_w) * out_h;
  for (int b = 1; b <= bands; ++b) {
    GDALRasterBandH band = GDALGetRasterBand(ds, b);
    std::vector<float> plane(cells);
    GDALRasterIOExtraArg extra;
    INIT_RASTERIO_EXTRA_ARG(extra);
    extra.eResampleAlg = GRIORA_NearestNeighbour;
    if (GDALRasterIOEx(band, GF_Read, 0, 0, width, height, plane.data(), out_w, out_h, GDT_Float32, 0, 0,
                       &extra) != CE_None)
      throw InputError(path, "band " + std::to_string(b), "", std::string("GDAL cannot read it: ") + CPLGetLastErrorMsg());
    if (b == bands) {
      map.count = std::move(plane);
    } else {
      if (GDALGetRasterDataType(band) == GDT_Byte)
        for (float& v : plane) v /= 255.0f;
      map.layer_names.push_back(GDALGetDescription(band));
      const char* bit = GDALGetMetadataItem(band, "BIT", nullptr);
      map.layer_bits.push_back(bit ? std::atoi(bit) : b - 1);
      map.probability.push_back(std::move(plane));
    }
  }
  return map;
}

std::string GdalVersion() { return GDALVersionInfo("RELEASE_NAME"); }

}  // namespace bev::fusemap
