// libbevforge_gdal.so: the only code that calls GDAL (gdalio/gdal_io.h says
// why it is a module). It links GDAL and nothing of bevforge's static
// libraries, so it needs no position-independent copy of them.
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>

#include "gdalio/gdal_io.h"

namespace bev::gdalio {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void ThrowGdal(const std::string& what, const fs::path& path) {
  throw std::runtime_error(path.string() + ": " + what + ": " + CPLGetLastErrorMsg());
}

void RemoveQuietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

// A CSL list freed on every path.
struct Options {
  char** list = nullptr;
  ~Options() { CSLDestroy(list); }
  void Set(const char* key, const std::string& value) { list = CSLSetNameValue(list, key, value.c_str()); }
};

class TiledGeoTiffWriter final : public RasterWriter {
 public:
  TiledGeoTiffWriter(GDALDatasetH dataset, fs::path path, GDALDataType type)
      : dataset_(dataset), path_(std::move(path)), type_(type) {}
  ~TiledGeoTiffWriter() override { Close(); }

  void WriteWindow(int band, int col0, int row0, int cols, int rows, const void* values) override {
    if (GDALRasterIO(GDALGetRasterBand(dataset_, band), GF_Write, col0, row0, cols, rows,
                     const_cast<void*>(values), cols, rows, type_, 0, 0) != CE_None)
      ThrowGdal("cannot write a block", path_);
  }
  void Close() override {
    if (dataset_) GDALClose(dataset_);
    dataset_ = nullptr;
  }

 private:
  GDALDatasetH dataset_;
  fs::path path_;
  GDALDataType type_;
};

class DatasetReader final : public RasterReader {
 public:
  explicit DatasetReader(GDALDatasetH dataset) : dataset_(dataset) {}
  ~DatasetReader() override { GDALClose(dataset_); }

  int width() const override { return GDALGetRasterXSize(dataset_); }
  int height() const override { return GDALGetRasterYSize(dataset_); }
  int bands() const override { return GDALGetRasterCount(dataset_); }
  std::optional<std::array<double, 6>> GeoTransform() const override {
    std::array<double, 6> gt;
    if (GDALGetGeoTransform(dataset_, gt.data()) != CE_None) return std::nullopt;
    return gt;
  }
  std::string ProjectionWkt() const override {
    const char* wkt = GDALGetProjectionRef(dataset_);
    return wkt ? wkt : "";
  }
  NameValues Metadata() const override {
    NameValues out;
    if (char** md = GDALGetMetadata(dataset_, nullptr))
      for (char** item = md; *item; ++item) {
        char* key = nullptr;
        const char* value = CPLParseNameValue(*item, &key);
        if (key && value) out.emplace_back(key, value);
        CPLFree(key);
      }
    return out;
  }
  std::string BandDescription(int band) const override { return GDALGetDescription(Band(band)); }
  std::optional<std::string> BandMetadataItem(int band, const std::string& key) const override {
    const char* value = GDALGetMetadataItem(Band(band), key.c_str(), nullptr);
    if (!value) return std::nullopt;
    return std::string(value);
  }
  bool BandIsByte(int band) const override { return GDALGetRasterDataType(Band(band)) == GDT_Byte; }
  bool ReadBand(int band, int out_width, int out_height, float* values) override {
    GDALRasterIOExtraArg extra;
    INIT_RASTERIO_EXTRA_ARG(extra);
    extra.eResampleAlg = GRIORA_NearestNeighbour;
    return GDALRasterIOEx(Band(band), GF_Read, 0, 0, width(), height(), values, out_width, out_height,
                          GDT_Float32, 0, 0, &extra) == CE_None;
  }

 private:
  GDALRasterBandH Band(int band) const { return GDALGetRasterBand(dataset_, band); }
  GDALDatasetH dataset_;
};

std::string ExportWkt(const OGRSpatialReference& srs) {
  char* text = nullptr;
  const char* options[] = {"FORMAT=WKT2_2019", nullptr};
  if (srs.exportToWkt(&text, options) != OGRERR_NONE || !text) {
    CPLFree(text);
    throw std::runtime_error("GDAL could not write the CRS as WKT");
  }
  std::string wkt(text);
  CPLFree(text);
  return wkt;
}

class Gdal final : public GdalApi {
 public:
  Gdal() {
    GDALAllRegister();
    // Errors come back as exceptions or LastErrorMessage(); nothing is
    // printed behind the caller's back.
    CPLSetErrorHandler(CPLQuietErrorHandler);
    // GDAL's block cache is bounded, so a city map streams through it.
    GDALSetCacheMax64(256ll << 20);
    // No GDALDestroy at exit: libgdal runs it itself when it is unloaded, and
    // from an atexit handler it would free what thread-local destructors have
    // already freed.
  }

  std::string Version() const override { return GDALVersionInfo("RELEASE_NAME"); }
  std::string LastErrorMessage() const override { return CPLGetLastErrorMsg(); }

  std::unique_ptr<RasterWriter> CreateTiledGeoTiff(const fs::path& path, const TiledGeoTiffSpec& spec) override {
    GDALDriverH gtiff = GDALGetDriverByName("GTiff");
    if (!gtiff) ThrowGdal("GDAL has no GTiff driver", path);
    Options options;
    options.Set("TILED", "YES");
    options.Set("BLOCKXSIZE", std::to_string(spec.tile_px));
    options.Set("BLOCKYSIZE", std::to_string(spec.tile_px));
    options.Set("COMPRESS", spec.compress);
    if (!spec.zstd_level.empty()) options.Set("ZSTD_LEVEL", spec.zstd_level);
    options.Set("BIGTIFF", "IF_SAFER");
    const GDALDataType type = spec.float32 ? GDT_Float32 : GDT_Byte;
    GDALDatasetH dataset = GDALCreate(gtiff, path.c_str(), spec.width, spec.height,
                                      static_cast<int>(spec.bands.size()), type, options.list);
    if (!dataset) ThrowGdal("cannot create the scratch GeoTIFF", path);
    auto writer = std::make_unique<TiledGeoTiffWriter>(dataset, path, type);
    double geotransform[6];
    std::copy(spec.geotransform.begin(), spec.geotransform.end(), geotransform);
    GDALSetGeoTransform(dataset, geotransform);
    if (GDALSetProjection(dataset, spec.crs_wkt.c_str()) != CE_None) ThrowGdal("cannot set the CRS", path);
    for (const auto& [key, value] : spec.metadata) GDALSetMetadataItem(dataset, key.c_str(), value.c_str(), nullptr);
    for (std::size_t b = 0; b < spec.bands.size(); ++b) {
      GDALRasterBandH band = GDALGetRasterBand(dataset, static_cast<int>(b) + 1);
      GDALSetDescription(band, spec.bands[b].description.c_str());
      for (const auto& [key, value] : spec.bands[b].metadata)
        GDALSetMetadataItem(band, key.c_str(), value.c_str(), nullptr);
    }
    return writer;
  }

  void CopyToCog(const fs::path& source, const fs::path& destination, const CogOptions& cog_options,
                 const fs::path& name_in_errors) override {
    GDALDatasetH input = GDALOpen(source.c_str(), GA_ReadOnly);
    if (!input) ThrowGdal("cannot reopen the scratch GeoTIFF", source);
    struct Closer {
      GDALDatasetH dataset;
      ~Closer() { GDALClose(dataset); }
    } closer{input};
    GDALDriverH cog = GDALGetDriverByName("COG");
    if (!cog) ThrowGdal("GDAL has no COG driver (GDAL >= 3.1 needed)", name_in_errors);
    Options options;
    options.Set("COMPRESS", cog_options.compress);
    options.Set("PREDICTOR", "YES");
    options.Set("BLOCKSIZE", std::to_string(cog_options.block_px));
    options.Set("OVERVIEWS", "IGNORE_EXISTING");
    options.Set("RESAMPLING", "AVERAGE");
    options.Set("BIGTIFF", "IF_SAFER");
    options.Set("NUM_THREADS", "1");
    GDALDatasetH out = GDALCreateCopy(cog, destination.c_str(), input, FALSE, options.list, nullptr, nullptr);
    if (!out) {
      RemoveQuietly(destination);
      ThrowGdal("GDAL's COG driver failed", name_in_errors);
    }
    GDALClose(out);
  }

  std::unique_ptr<RasterReader> Open(const fs::path& path) override {
    GDALDatasetH dataset = GDALOpen(path.c_str(), GA_ReadOnly);
    if (!dataset) return nullptr;
    return std::make_unique<DatasetReader>(dataset);
  }

  std::string ProjectedCrsWkt(const std::string& proj, const std::string& name) override {
    OGRSpatialReference srs;
    if (srs.importFromProj4(proj.c_str()) != OGRERR_NONE)
      throw std::runtime_error("GDAL refused the projection " + proj);
    srs.SetProjCS(name.c_str());
    return ExportWkt(srs);
  }

  std::string LocalMetricCrsWkt(const std::string& name) override {
    OGRSpatialReference srs;
    srs.SetLocalCS(name.c_str());
    srs.SetLinearUnits(SRS_UL_METER, 1.0);
    return ExportWkt(srs);
  }
};

}  // namespace
}  // namespace bev::gdalio

// The module's one entry point (gdalio/gdal_io.h, kEntrySymbol). GDAL is set
// up once, on the first call, which LoadGdal() makes under its own lock.
// Returns the GdalApi (core/loadable_module.h: every module's entry returns void*).
extern "C" __attribute__((visibility("default"))) void* bevforge_gdal_api(int interface_version) {
  if (interface_version != bev::gdalio::kInterfaceVersion) return nullptr;
  static bev::gdalio::Gdal gdal;
  return static_cast<bev::gdalio::GdalApi*>(&gdal);
}
