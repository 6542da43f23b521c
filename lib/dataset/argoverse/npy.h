#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/npy.h"

namespace bev::dataset::argoverse {

using NpyDtype = bev::NpyDtype;

// A read-only .npy array (format versions 1.0, 2.0, 3.0). From a file the data is
// memory-mapped (RAII: unmapped when the last copy goes), so a city raster of
// tens of MB costs no read until touched. Elements are stored in C order unless
// fortran_order(); data() is the raw little-endian element bytes.
class NpyArray {
 public:
  // Throws InputError naming `path`: bad magic, unknown version, a header that
  // is not the dict numpy writes, unsupported descr, or a body shorter than
  // shape * item_size.
  static NpyArray Read(const std::filesystem::path& path);
  // Same checks on bytes already in memory (tests, small files).
  static NpyArray Parse(std::vector<std::uint8_t> bytes, const std::filesystem::path& source);

  const NpyDtype& dtype() const { return dtype_; }
  const std::vector<std::int64_t>& shape() const { return shape_; }
  bool fortran_order() const { return fortran_order_; }
  int format_major_version() const { return major_version_; }
  std::size_t num_elements() const;
  std::span<const std::uint8_t> data() const { return data_; }
  const std::filesystem::path& source() const { return source_; }

  // Element `flat_index` (in storage order) converted to double. Any alignment.
  double ValueAsDouble(std::size_t flat_index) const;

 private:
  NpyArray() = default;
  void ParseHeader(std::span<const std::uint8_t> bytes);

  std::shared_ptr<const void> storage_;  // the mapping or the owned vector
  std::span<const std::uint8_t> data_;
  NpyDtype dtype_;
  std::vector<std::int64_t> shape_;
  bool fortran_order_ = false;
  int major_version_ = 1;
  std::filesystem::path source_;
};

// Reads a 3x3 float .npy (Argoverse's npyimage_to_city_se2). The last row must
// be [0, 0, 1] (an affine map); throws InputError otherwise.
Eigen::Matrix3d ReadSe2Matrix(const std::filesystem::path& path);
Eigen::Matrix3d Se2MatrixFromNpy(const NpyArray& array);

}  // namespace bev::dataset::argoverse
