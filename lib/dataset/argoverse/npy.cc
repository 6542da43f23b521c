#include "dataset/argoverse/npy.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>
#include <string_view>

#include "core/files.h"
#include "core/input_error.h"
#include "scene/validate.h"

namespace bev::dataset::argoverse {
namespace {

constexpr std::string_view kMagic = "\x93NUMPY";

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

// A minimal reader of the Python literal numpy writes as the header:
// {'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }
class HeaderScanner {
 public:
  HeaderScanner(std::string_view text, const std::filesystem::path& source)
      : text_(text), source_(source) {}

  void SkipSpace() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  bool Consume(char c) {
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }
  void Expect(char c, const std::string& field) {
    if (!Consume(c)) Fail(field, std::string("expected '") + c + "'");
  }
  std::string String(const std::string& field) {
    SkipSpace();
    if (pos_ >= text_.size() || (text_[pos_] != '\'' && text_[pos_] != '"'))
      Fail(field, "expected a quoted string");
    const char quote = text_[pos_++];
    const std::size_t end = text_.find(quote, pos_);
    if (end == std::string_view::npos) Fail(field, "unterminated string");
    std::string value(text_.substr(pos_, end - pos_));
    pos_ = end + 1;
    return value;
  }
  bool Bool(const std::string& field) {
    SkipSpace();
    if (text_.substr(pos_, 4) == "True") {
      pos_ += 4;
      return true;
    }
    if (text_.substr(pos_, 5) == "False") {
      pos_ += 5;
      return false;
    }
    Fail(field, "expected True or False");
  }
  std::vector<std::int64_t> IntTuple(const std::string& field) {
    Expect('(', field);
    std::vector<std::int64_t> values;
    while (!Consume(')')) {
      SkipSpace();
      std::int64_t v = 0;
      const char* begin = text_.data() + pos_;
      const auto [ptr, ec] = std::from_chars(begin, text_.data() + text_.size(), v);
      if (ec != std::errc() || v < 0) Fail(field, "expected a tuple of non-negative integers");
      pos_ += static_cast<std::size_t>(ptr - begin);
      values.push_back(v);
      if (!Consume(',')) {
        Expect(')', field);
        break;
      }
    }
    return values;
  }
  [[noreturn]] void Fail(const std::string& field, const std::string& problem) const {
    throw InputError(source_, "header", field, problem + " in '" + std::string(text_) + "'");
  }

 private:
  std::string_view text_;
  const std::filesystem::path& source_;
  std::size_t pos_ = 0;
};

std::optional<NpyDtype> ParseDescr(const std::string& descr) {
  if (descr.size() < 3) return std::nullopt;
  const char order = descr[0];
  const char kind = descr[1];
  int size = 0;
  const auto [ptr, ec] = std::from_chars(descr.data() + 2, descr.data() + descr.size(), size);
  if (ec != std::errc() || ptr != descr.data() + descr.size()) return std::nullopt;
  if (kind != 'b' && kind != 'u' && kind != 'i' && kind != 'f') return std::nullopt;
  if (kind == 'b' && size != 1) return std::nullopt;
  if ((kind == 'u' || kind == 'i') && size != 1 && size != 2 && size != 4 && size != 8)
    return std::nullopt;
  if (kind == 'f' && size != 4 && size != 8) return std::nullopt;
  // '|' means "byte order irrelevant" (1-byte types); '=' is native, which on
  // every platform we build for is little-endian. '>' is refused.
  if (order != '<' && order != '|' && order != '=') return std::nullopt;
  if (order == '|' && size != 1) return std::nullopt;
  return NpyDtype{kind, size, descr};
}

}  // namespace

std::size_t NpyArray::num_elements() const {
  std::size_t n = 1;
  for (const std::int64_t d : shape_) n *= static_cast<std::size_t>(d);
  return n;
}

void NpyArray::ParseHeader(std::span<const std::uint8_t> bytes) {
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  if (all.size() < 10 || all.substr(0, kMagic.size()) != kMagic)
    throw InputError(source_, "header", "magic", "not an .npy file (expected \\x93NUMPY)");
  major_version_ = bytes[6];
  std::size_t header_len = 0;
  std::size_t prefix = 0;
  if (major_version_ == 1) {
    header_len = bytes[8] | (static_cast<std::size_t>(bytes[9]) << 8);
    prefix = 10;
  } else if (major_version_ == 2 || major_version_ == 3) {
    if (all.size() < 12) throw InputError(source_, "header", "header_len", "file truncated");
    header_len = bytes[8] | (static_cast<std::size_t>(bytes[9]) << 8) |
                 (static_cast<std::size_t>(bytes[10]) << 16) |
                 (static_cast<std::size_t>(bytes[11]) << 24);
    prefix = 12;
  } else {
    throw InputError(source_, "header", "version",
                     "unsupported format version " + std::to_string(major_version_));
  }
  if (header_len > all.size() - prefix)
    throw InputError(source_, "header", "header_len", "header runs past the end of the file");
  HeaderScanner scan(all.substr(prefix, header_len), source_);
  bool have_descr = false, have_order = false, have_shape = false;
  scan.Expect('{', "dict");
  while (!scan.Consume('}')) {
    const std::string key = scan.String("key");
    scan.Expect(':', key);
    if (key == "descr") {
      const std::string descr = scan.String(key);
      const std::optional<NpyDtype> dtype = ParseDescr(descr);
      if (!dtype) scan.Fail(key, "unsupported dtype '" + descr + "'");
      dtype_ = *dtype;
      have_descr = true;
    } else if (key == "fortran_order") {
      fortran_order_ = scan.Bool(key);
      have_order = true;
    } else if (key == "shape") {
      shape_ = scan.IntTuple(key);
      have_shape = true;
    } else {
      scan.Fail(key, "unknown key");
    }
    if (!scan.Consume(',')) {
      scan.Expect('}', "dict");
      break;
    }
  }
  if (!have_descr) throw InputError(source_, "header", "descr", "missing");
  if (!have_order) throw InputError(source_, "header", "fortran_order", "missing");
  if (!have_shape) throw InputError(source_, "header", "shape", "missing");

  const std::size_t offset = prefix + header_len;
  std::size_t count = 1;
  for (const std::int64_t d : shape_) {
    if (d != 0 && count > std::numeric_limits<std::size_t>::max() / static_cast<std::size_t>(d))
      throw InputError(source_, "header", "shape", "too large");
    count *= static_cast<std::size_t>(d);
  }
  const std::size_t available = bytes.size() - offset;
  if (count > available / static_cast<std::size_t>(dtype_.item_size))
    throw InputError(source_, "data", "shape",
                     "truncated: shape needs " + std::to_string(count * dtype_.item_size) +
                         " bytes, file has " + std::to_string(available));
  data_ = bytes.subspan(offset, count * static_cast<std::size_t>(dtype_.item_size));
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
