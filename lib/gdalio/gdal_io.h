#pragma once

#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

// GDAL, loaded when first needed. libgdal pulls in ~110 shared libraries, a
// tenth of a second of dynamic loading that every `bevforge` run would pay;
// only fused maps (fuse, view of a .tif, splits check --maps) use it. So the
// GDAL calls live in a module, libbevforge_gdal.so (gdalio/module/), that
// LoadGdal() dlopens on first use, and nothing else links GDAL.
//
// The module is a thin adaptor: plain values in, GDAL's results out. What a
// fused map holds, its checks and its error messages stay in fusemap/. The
// module and the binary come from one build (same compiler, same libstdc++),
// so std types and exceptions cross the boundary; a module from another build
// is refused by kInterfaceVersion.
namespace bev::gdalio {

using NameValues = std::vector<std::pair<std::string, std::string>>;

// A tiled GeoTIFF to stream bands into (GDAL's GTiff driver).
struct TiledGeoTiffSpec {
  int width = 0, height = 0;
  bool float32 = true;  // else bytes
  int tile_px = 512;
  std::string compress;  // GTiff COMPRESS, e.g. "ZSTD"
  std::string zstd_level;
  std::array<double, 6> geotransform{};  // GDAL's order
  std::string crs_wkt;
  NameValues metadata;  // the dataset's
  struct Band {
    std::string description;
    NameValues metadata;
  };
  std::vector<Band> bands;
};

// GDAL's COG driver options for CopyToCog.
struct CogOptions {
  std::string compress;  // "DEFLATE" / "ZSTD"
  int block_px = 512;
};

// Bands of an open raster are numbered from 1, as in GDAL.
class RasterWriter {
 public:
  virtual ~RasterWriter() = default;
  // A window of band `band`: rows x cols values (the spec's type), row-major.
  // Throws std::runtime_error "<file>: cannot write a block: <GDAL's message>".
  virtual void WriteWindow(int band, int col0, int row0, int cols, int rows, const void* values) = 0;
  // Flushes and closes the file; the writer is unusable afterwards.
  virtual void Close() = 0;
};

class RasterReader {
 public:
  virtual ~RasterReader() = default;
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual int bands() const = 0;
  virtual std::optional<std::array<double, 6>> GeoTransform() const = 0;
  virtual std::string ProjectionWkt() const = 0;
  virtual NameValues Metadata() const = 0;  // the dataset's default domain
  virtual std::string BandDescription(int band) const = 0;
  virtual std::optional<std::string> BandMetadataItem(int band, const std::string& key) const = 0;
  virtual bool BandIsByte(int band) const = 0;
  // The whole band resampled (nearest, GDAL picks overviews) to out_width x
  // out_height floats, row-major. False on failure: see LastErrorMessage().
  virtual bool ReadBand(int band, int out_width, int out_height, float* values) = 0;
};

class GdalApi {
 public:
  virtual ~GdalApi() = default;
  virtual std::string Version() const = 0;  // GDAL's RELEASE_NAME
  // The message of GDAL's last error on this thread.
  virtual std::string LastErrorMessage() const = 0;

  // Creates `path` (an existing file is replaced). Throws std::runtime_error
  // "<path>: <what>: <GDAL's message>".
  virtual std::unique_ptr<RasterWriter> CreateTiledGeoTiff(const std::filesystem::path& path,
                                                           const TiledGeoTiffSpec& spec) = 0;
  // GDAL's COG driver copies `source` to `destination` (overviews averaged,
  // predictor, BigTIFF if needed, one thread). Throws std::runtime_error
  // naming `name_in_errors` (the file the caller is making).
  virtual void CopyToCog(const std::filesystem::path& source, const std::filesystem::path& destination,
                         const CogOptions& options, const std::filesystem::path& name_in_errors) = 0;
  // nullptr when GDAL cannot open it: see LastErrorMessage().
  virtual std::unique_ptr<RasterReader> Open(const std::filesystem::path& path) = 0;

  // WKT2 (2019) of a CRS given as a PROJ string and renamed `name`, or of a
  // local (engineering) metric CRS named `name`. Throws std::runtime_error.
  virtual std::string ProjectedCrsWkt(const std::string& proj, const std::string& name) = 0;
  virtual std::string LocalMetricCrsWkt(const std::string& name) = 0;
};

// The module could not be found or loaded: an installation problem, not bad
// input. The message names every file tried and why each failed.
class GdalModuleError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The module's file name, and the environment variable that, when set, names
// the one file to load instead of searching.
inline constexpr const char* kModuleFileName = "libbevforge_gdal.so";
inline constexpr const char* kModuleEnvVar = "BEV_GDAL_MODULE";

// Bumped whenever this header changes in a way the module must match.
inline constexpr int kInterfaceVersion = 2;
// The one symbol the module exports: extern "C" void* bevforge_gdal_api(int
// interface_version), its GdalApi, nullptr when the versions differ.
inline constexpr const char* kEntrySymbol = "bevforge_gdal_api";

// Loads the module on the first call (thread-safe) and returns its GDAL, set
// up (drivers registered, errors quiet, 256 MB block cache). Looks in
// $BEV_GDAL_MODULE when set, else beside the running executable, then where
// this build put it. Throws GdalModuleError; a later call tries again.
GdalApi& LoadGdal();

}  // namespace bev::gdalio
