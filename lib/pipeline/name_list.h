#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace bev::pipeline {

// One name a line (scene names, log ids); blank lines and '#' comments skipped.
struct NameListEntry {
  std::string name;
  int line = 0;  // 1-based, for error messages
};
struct NameList {
  std::filesystem::path file;
  std::vector<NameListEntry> entries;
  std::vector<std::string> names() const;
};

// Throws InputError naming the file when it cannot be read, and the line of a
// name listed twice.
NameList ReadNameList(const std::filesystem::path& file);
// ReadNameList for a --scenes / --logs selection: a list of no names is an
// InputError naming the file (it would otherwise select everything).
NameList ReadSelectionList(const std::filesystem::path& file);

// Throws InputError naming file and line of the first entry not in `known`.
void RequireKnownNames(const NameList& list, const std::vector<std::string>& known,
                       const std::string& what);

// Where --split NAME looks: $BEVFORGE_SPLITS_DIR, else the splits/ directory of
// the source tree the binary was built from.
std::filesystem::path SplitFile(const std::string& dataset, const std::string& split_name);

}  // namespace bev::pipeline
