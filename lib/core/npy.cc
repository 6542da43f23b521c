#include "core/npy.h"

#include <cctype>
#include <charconv>
#include <cstring>
#include <limits>
#include <optional>
#include <string_view>

#include "core/input_error.h"

namespace bev {
namespace {

constexpr std::string_view kMagic = "\x93NUMPY";

// A reader of the Python literal numpy writes as the header:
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
  std::vector<std::size_t> IntTuple(const std::string& field) {
    Expect('(', field);
    std::vector<std::size_t> values;
    while (!Consume(')')) {
      SkipSpace();
      std::int64_t v = 0;
      const char* begin = text_.data() + pos_;
      const auto [ptr, ec] = std::from_chars(begin, text_.data() + text_.size(), v);
      if (ec != std::errc() || v < 0) Fail(field, "expected a tuple of non-negative integers");
      pos_ += static_cast<std::size_t>(ptr - begin);
      values.push_back(static_cast<std::size_t>(v));
      if (!Consume(',')) {
        Expect(')', field);
        break;
      }
    }
    return values;
  }
  bool AtEnd() {
    SkipSpace();
    return pos_ == text_.size();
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
  if (kind == 'f' && size != 2 && size != 4 && size != 8) return std::nullopt;
  // '|' means "byte order irrelevant" (1-byte types); '=' is native, which on
  // every platform we build for is little-endian. '>' is refused.
  if (order != '<' && order != '|' && order != '=') return std::nullopt;
  if (order == '|' && size != 1) return std::nullopt;
  return NpyDtype{kind, size, descr};
}

}  // namespace

std::size_t NpyHeader::num_items() const {
  std::size_t n = 1;
  for (const std::size_t d : shape) n *= d;
  return n;
}

NpyHeader ParseNpyHeader(std::span<const std::uint8_t> bytes, const std::filesystem::path& source) {
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  if (all.size() < 10 || all.substr(0, kMagic.size()) != kMagic)
    throw InputError(source, "header", "magic", "not an .npy file (expected \\x93NUMPY)");
  NpyHeader npy;
  npy.major_version = bytes[6];
  std::size_t header_len = 0;
  std::size_t prefix = 0;
  if ((npy.major_version < 1 || npy.major_version > 3) || bytes[7] != 0)
    throw InputError(source, "header", "version",
                     "unsupported format version " + std::to_string(npy.major_version) + "." +
                         std::to_string(bytes[7]) + " (expected format 1.0, 2.0 or 3.0, as numpy writes)");
  if (npy.major_version == 1) {
    header_len = bytes[8] | (static_cast<std::size_t>(bytes[9]) << 8);
    prefix = 10;
  } else {
    if (all.size() < 12) throw InputError(source, "header", "header_len", "file truncated");
    header_len = bytes[8] | (static_cast<std::size_t>(bytes[9]) << 8) |
                 (static_cast<std::size_t>(bytes[10]) << 16) |
                 (static_cast<std::size_t>(bytes[11]) << 24);
    prefix = 12;
  }
  if (header_len > all.size() - prefix)
    throw InputError(source, "header", "header_len", "header runs past the end of the file");
  HeaderScanner scan(all.substr(prefix, header_len), source);
  bool have_descr = false, have_order = false, have_shape = false;
  scan.Expect('{', "dict");
  while (!scan.Consume('}')) {
    const std::string key = scan.String("key");
    scan.Expect(':', key);
    bool* seen = key == "descr" ? &have_descr : key == "fortran_order" ? &have_order
                 : key == "shape"                                       ? &have_shape
                                                                        : nullptr;
    if (seen == nullptr) scan.Fail(key, "unknown key");
    if (*seen) scan.Fail(key, "given twice");
    *seen = true;
    if (key == "descr") {
      const std::string descr = scan.String(key);
      const std::optional<NpyDtype> dtype = ParseDescr(descr);
      if (!dtype) scan.Fail(key, "unsupported dtype '" + descr + "'");
      npy.dtype = *dtype;
    } else if (key == "fortran_order") {
      npy.fortran_order = scan.Bool(key);
    } else {
      npy.shape = scan.IntTuple(key);
    }
    if (!scan.Consume(',')) {
      scan.Expect('}', "dict");
      break;
    }
  }
  if (!scan.AtEnd()) scan.Fail("dict", "text after the dict");
  if (!have_descr) throw InputError(source, "header", "descr", "missing");
  if (!have_order) throw InputError(source, "header", "fortran_order", "missing");
  if (!have_shape) throw InputError(source, "header", "shape", "missing");

  npy.header_bytes = prefix + header_len;
  std::size_t count = 1;
  for (const std::size_t d : npy.shape) {
    if (d != 0 && count > std::numeric_limits<std::size_t>::max() / d)
      throw InputError(source, "header", "shape", "too large");
    count *= d;
  }
  const std::size_t available = bytes.size() - npy.header_bytes;
  if (count > available / static_cast<std::size_t>(npy.dtype.item_size))
    throw InputError(source, "data", "shape",
                     "truncated: shape needs " + std::to_string(count * npy.dtype.item_size) +
                         " bytes, file has " + std::to_string(available));
  return npy;
}

std::vector<std::uint8_t> EncodeNpyHeader(const std::string& descr, std::span<const std::size_t> shape) {
  std::string tuple;
  for (const std::size_t d : shape) tuple += (tuple.empty() ? "" : ", ") + std::to_string(d);
  if (shape.size() == 1) tuple += ",";
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': (" + tuple + "), }";
  constexpr std::size_t kPreamble = 10;  // magic, version, uint16 length
  const std::size_t total = (kPreamble + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - kPreamble - dict.size() - 1, ' ');
  dict += '\n';
  std::string header(kMagic);
  header += {'\x01', '\x00', static_cast<char>(dict.size() & 0xff), static_cast<char>(dict.size() >> 8)};
  header += dict;
  return std::vector<std::uint8_t>(header.begin(), header.end());
}

}  // namespace bev
