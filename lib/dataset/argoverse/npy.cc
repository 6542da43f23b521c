#include "dataset/argoverse/npy.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>

#include "core/files.h"
#include "core/input_error.h"
#include "core/npy.h"
#include "scene/validate.h"

namespace bev::dataset::argoverse {
namespace {

// Owns one read-only private mapping of a whole file.
class Mapping {
 public:
  explicit Mapping(const std::filesystem::path& path) {
    const int fd = OpenRegularFile(path, &size_);
    if (size_ > 0) {
      address_ = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
      if (address_ == MAP_FAILED) {
        ::close(fd);
        address_ = nullptr;
        throw InputError(path, std::string("mmap failed: ") + std::strerror(errno));
      }
    }
    ::close(fd);  // the mapping keeps the file referenced
  }
  ~Mapping() {
    if (address_ != nullptr) ::munmap(address_, size_);
  }
  Mapping(const Mapping&) = delete;
  Mapping& operator=(const Mapping&) = delete;
  std::span<const std::uint8_t> bytes() const {
    return {static_cast<const std::uint8_t*>(address_), size_};
  }

 private:
  void* address_ = nullptr;
  std::size_t size_ = 0;
};

}  // namespace

std::size_t NpyArray::num_elements() const {
  std::size_t n = 1;
  for (const std::int64_t d : shape_) n *= static_cast<std::size_t>(d);
  return n;
}

void NpyArray::ParseHeader(std::span<const std::uint8_t> bytes) {
  const NpyHeader header = ParseNpyHeader(bytes, source_);
  // ValueAsDouble reads float32 and float64 only.
  if (header.dtype.kind == 'f' && header.dtype.item_size == 2)
    throw InputError(source_, "header", "descr", "unsupported dtype '" + header.dtype.descr + "'");
  dtype_ = header.dtype;
  major_version_ = header.major_version;
  fortran_order_ = header.fortran_order;
  shape_.assign(header.shape.begin(), header.shape.end());
  data_ = bytes.subspan(header.header_bytes, header.num_items() * static_cast<std::size_t>(dtype_.item_size));
}

NpyArray NpyArray::Read(const std::filesystem::path& path) {
  NpyArray array;
  array.source_ = path;
  auto mapping = std::make_shared<const Mapping>(path);
  array.ParseHeader(mapping->bytes());
  array.storage_ = std::move(mapping);
  return array;
}

NpyArray NpyArray::Parse(std::vector<std::uint8_t> bytes, const std::filesystem::path& source) {
  NpyArray array;
  array.source_ = source;
  auto owned = std::make_shared<const std::vector<std::uint8_t>>(std::move(bytes));
  array.ParseHeader(*owned);
  array.storage_ = std::move(owned);
  return array;
}

double NpyArray::ValueAsDouble(std::size_t flat_index) const {
  const std::uint8_t* p = data_.data() + flat_index * static_cast<std::size_t>(dtype_.item_size);
  auto load = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  switch (dtype_.kind) {
    case 'f': return dtype_.item_size == 4 ? load(float{}) : load(double{});
    case 'b':
    case 'u':
      switch (dtype_.item_size) {
        case 1: return load(std::uint8_t{});
        case 2: return load(std::uint16_t{});
        case 4: return load(std::uint32_t{});
        default: return load(std::uint64_t{});
      }
    default:
      switch (dtype_.item_size) {
        case 1: return load(std::int8_t{});
        case 2: return load(std::int16_t{});
        case 4: return load(std::int32_t{});
        default: return load(std::int64_t{});
      }
  }
}

Eigen::Matrix3d Se2MatrixFromNpy(const NpyArray& array) {
  if (array.dtype().kind != 'f')
    throw InputError(array.source(), "header", "descr",
                     "expected a float matrix, got '" + array.dtype().descr + "'");
  if (array.shape() != std::vector<std::int64_t>{3, 3})
    throw InputError(array.source(), "header", "shape", "expected (3, 3)");
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      m(r, c) = array.ValueAsDouble(array.fortran_order() ? c * 3 + r : r * 3 + c);
  if (!m.allFinite()) throw InputError(array.source(), "data", "values", "not all finite");
  if (std::abs(m(2, 0)) > 1e-9 || std::abs(m(2, 1)) > 1e-9 || std::abs(m(2, 2) - 1) > 1e-9)
    throw InputError(array.source(), "data", "row 2", "an SE(2) matrix ends in [0, 0, 1]");
  // A rotation (and, if anything, a scale): a singular block maps the city to a line.
  if (!(std::abs(m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0)) > 1e-9))
    throw InputError(array.source(), "data", "rotation", "singular 2x2 block (determinant 0)");
  scene::ValidateTranslation(m.col(2).data(), 2, {array.source(), "data"}, "translation");
  return m;
}

Eigen::Matrix3d ReadSe2Matrix(const std::filesystem::path& path) {
  return Se2MatrixFromNpy(NpyArray::Parse(ReadFileBytes(path), path));
}

}  // namespace bev::dataset::argoverse
