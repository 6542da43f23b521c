#include "synth/json_out.h"

#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <cmath>
#include <stdexcept>
#include <system_error>

#include "core/check.h"
#include "core/files.h"

namespace bev::synth {

void AppendPythonFloat(double value, std::string* out) {
  BEV_CHECK(std::isfinite(value));
  if (value == 0.0) {
    out->append(std::signbit(value) ? "-0.0" : "0.0");
    return;
  }
  // Shortest round-trip digits in scientific form: [-]d[.ddd]e[+-]XX.
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::scientific);
  BEV_CHECK(result.ec == std::errc());
  const std::string_view sci(buf, result.ptr - buf);
  const std::size_t e_pos = sci.find('e');
  const bool negative = sci[0] == '-';
  std::string digits;
  for (const char c : sci.substr(negative ? 1 : 0, e_pos - (negative ? 1 : 0)))
    if (c != '.') digits.push_back(c);
  int exponent = 0;
  std::from_chars(sci.data() + e_pos + (sci[e_pos + 1] == '+' ? 2 : 1), sci.data() + sci.size(),
                  exponent);
  if (negative) out->push_back('-');
  if (exponent >= -4 && exponent < 16) {
    if (exponent < 0) {
      out->append("0.");
      out->append(static_cast<std::size_t>(-exponent - 1), '0');
      out->append(digits);
    } else if (static_cast<int>(digits.size()) <= exponent + 1) {
      out->append(digits);
      out->append(static_cast<std::size_t>(exponent + 1 - static_cast<int>(digits.size())), '0');
      out->append(".0");
    } else {
      out->append(digits, 0, exponent + 1);
      out->push_back('.');
      out->append(digits, exponent + 1);
    }
    return;
  }
  out->push_back(digits[0]);
  if (digits.size() > 1) {
    out->push_back('.');
    out->append(digits, 1);
  }
  out->push_back('e');
  out->push_back(exponent < 0 ? '-' : '+');
  const int magnitude = std::abs(exponent);
  if (magnitude < 10) out->push_back('0');
  out->append(std::to_string(magnitude));
}

JsonStreamWriter::JsonStreamWriter(std::filesystem::path path) : path_(std::move(path)) {
  std::filesystem::create_directories(path_.parent_path());
  // O_EXCL | O_NOFOLLOW under an unpredictable name (core/files.h): a symlink
  // planted at a temp name is never written through.
  const int fd = CreateTempFileFor(path_, &temp_path_);
  file_ = ::fdopen(fd, "wb");
  if (file_ == nullptr) {
    ::close(fd);
    throw std::runtime_error("cannot write " + temp_path_.string());
  }
  buffer_.reserve(1 << 20);
}

JsonStreamWriter::~JsonStreamWriter() {
  if (file_ != nullptr) {
    std::fclose(file_);
    std::error_code ignored;
    std::filesystem::remove(temp_path_, ignored);
  }
}

void JsonStreamWriter::Flush() {
  if (buffer_.empty()) return;
  if (std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size())
    throw std::runtime_error("write failed: " + temp_path_.string());
  bytes_ += buffer_.size();
  buffer_.clear();
}

void JsonStreamWriter::BeforeValue() {
  if (after_key_) {
    after_key_ = false;
    return;
  }
  if (has_item_.empty()) return;
  if (has_item_.back() == '1') buffer_.append(compact ? ", " : ",\n");
  else if (!compact) buffer_.push_back('\n');
  has_item_.back() = '1';
  if (buffer_.size() > (1u << 20)) Flush();
}

void JsonStreamWriter::BeginArray() {
  BeforeValue();
  buffer_.push_back('[');
  has_item_.push_back('0');
}

void JsonStreamWriter::EndArray() {
  BEV_CHECK(!has_item_.empty());
  if (has_item_.back() == '1' && !compact) buffer_.push_back('\n');
  has_item_.pop_back();
  buffer_.push_back(']');
}

void JsonStreamWriter::BeginObject() {
  BeforeValue();
  buffer_.push_back('{');
  has_item_.push_back('0');
}

void JsonStreamWriter::EndObject() {
  BEV_CHECK(!has_item_.empty() && !after_key_);
  if (has_item_.back() == '1' && !compact) buffer_.push_back('\n');
  has_item_.pop_back();
  buffer_.push_back('}');
}

void JsonStreamWriter::Key(std::string_view key) {
  BeforeValue();
  Quoted(key);
  buffer_.append(": ");
  after_key_ = true;
}

void JsonStreamWriter::Quoted(std::string_view text) {
  buffer_.push_back('"');
  for (const char c : text) {
    BEV_CHECK(static_cast<unsigned char>(c) >= 0x20);  // our strings hold no control characters
    if (c == '"' || c == '\\') buffer_.push_back('\\');
    buffer_.push_back(c);
  }
  buffer_.push_back('"');
}

void JsonStreamWriter::String(std::string_view value) {
  BeforeValue();
  Quoted(value);
}

void JsonStreamWriter::Int(std::int64_t value) {
  BeforeValue();
  buffer_.append(std::to_string(value));
}

void JsonStreamWriter::Float(double value) {
  BeforeValue();
  AppendPythonFloat(value, &buffer_);
}

void JsonStreamWriter::Bool(bool value) {
  BeforeValue();
  buffer_.append(value ? "true" : "false");
}

void JsonStreamWriter::Floats(std::span<const double> values) {
  BeginArray();
  for (const double v : values) Float(v);
  EndArray();
}

void JsonStreamWriter::Strings(std::span<const std::string> values) {
  BeginArray();
  for (const std::string& v : values) String(v);
  EndArray();
}

std::uint64_t JsonStreamWriter::Finish() {
  BEV_CHECK(has_item_.empty());
  if (!compact) buffer_.push_back('\n');
  Flush();
  if (std::fclose(file_) != 0) {
    file_ = nullptr;
    throw std::runtime_error("close failed: " + temp_path_.string());
  }
  file_ = nullptr;
  std::filesystem::rename(temp_path_, path_);
  return bytes_;
}

}  // namespace bev::synth
