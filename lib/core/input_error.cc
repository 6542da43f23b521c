#include "core/input_error.h"

namespace bev {
namespace {

std::string Compose(const std::filesystem::path& file, const std::string& record,
                    const std::string& field, const std::string& problem) {
  std::string text = file.string();
  if (!record.empty()) text += ": record " + record;
  if (!field.empty()) text += ": field '" + field + "'";
  return text + ": " + problem;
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
