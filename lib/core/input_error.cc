#include "core/input_error.h"

namespace bev {
namespace {

// Control bytes (NUL above all, which would end what()) as \xNN, so a
// hostile string from a file prints whole and cannot forge terminal output.
std::string Printable(const std::string& text) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 || byte == 0x7f) {
      out += "\\x";
      out += kHex[byte >> 4];
      out += kHex[byte & 15];
    } else {
      out += c;
    }
  }
  return out;
}

std::string Compose(const std::filesystem::path& file, const std::string& record,
                    const std::string& field, const std::string& problem) {
  std::string text = file.string();
  if (!record.empty()) text += ": record " + record;
  if (!field.empty()) text += ": field '" + field + "'";
  return Printable(text + ": " + problem);
}

}  // namespace

InputError::InputError(const std::filesystem::path& file, const std::string& record,
                       const std::string& field, const std::string& problem)
    : std::runtime_error(Compose(file, record, field, problem)),
      file_(file),
      record_(record),
      field_(field),
      problem_(problem) {}

InputError::InputError(const std::filesystem::path& file, std::size_t record_index,
                       const std::string& field, const std::string& problem)
    : InputError(file, std::to_string(record_index), field, problem) {}

InputError::InputError(const std::filesystem::path& file, const std::string& problem)
    : InputError(file, std::string(), std::string(), problem) {}

}  // namespace bev
