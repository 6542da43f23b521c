#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>

namespace bev {

// Bad data in a dataset file. The message names the file, the record (an index
// or a token) and the field, e.g.
//   ".../ego_pose.json: record 12: field 'rotation': expected 4 numbers".
class InputError : public std::runtime_error {
 public:
  InputError(const std::filesystem::path& file, const std::string& record,
             const std::string& field, const std::string& problem);
  InputError(const std::filesystem::path& file, std::size_t record_index,
             const std::string& field, const std::string& problem);
  // A whole-file problem (missing, unreadable, truncated).
  InputError(const std::filesystem::path& file, const std::string& problem);

  const std::filesystem::path& file() const { return file_; }
  const std::string& record() const { return record_; }
  const std::string& field() const { return field_; }
  const std::string& problem() const { return problem_; }

 private:
  std::filesystem::path file_;
  std::string record_;
  std::string field_;
  std::string problem_;
};

}  // namespace bev
