#include "pipeline/name_list.h"

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "core/files.h"
#include "core/input_error.h"

#ifndef BEV_SPLITS_DIR
#define BEV_SPLITS_DIR "splits"
#endif

namespace bev::pipeline {

std::vector<std::string> NameList::names() const {
  std::vector<std::string> out;
  out.reserve(entries.size());
  for (const NameListEntry& entry : entries) out.push_back(entry.name);
  return out;
}

NameList ReadNameList(const std::filesystem::path& file) {
  NameList list{file, {}};
  std::istringstream in(ReadFileText(file));
  std::unordered_map<std::string, int> first_line;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    const auto begin = line.find_first_not_of(" \t\r");
    if (begin == std::string::npos) continue;
    const auto end = line.find_last_not_of(" \t\r");
    std::string name = line.substr(begin, end - begin + 1);
    const auto [it, inserted] = first_line.emplace(name, number);
    if (!inserted)
      throw InputError(file, "line " + std::to_string(number), "",
                       "'" + name + "' is listed twice (first on line " +
                           std::to_string(it->second) + ")");
    list.entries.push_back({std::move(name), number});
  }
  return list;
}

NameList ReadSelectionList(const std::filesystem::path& file) {
  NameList list = ReadNameList(file);
  // An empty selection is a mistake, never "everything".
  if (list.entries.empty())
    throw InputError(file, "lists no names (every line is blank or a comment)");
  return list;
}

void RequireKnownNames(const NameList& list, const std::vector<std::string>& known,
                       const std::string& what) {
  const std::unordered_set<std::string> known_set(known.begin(), known.end());
  for (const NameListEntry& entry : list.entries)
    if (!known_set.count(entry.name))
      throw InputError(list.file, "line " + std::to_string(entry.line), "",
                       "unknown " + what + " '" + entry.name + "'");
}

std::filesystem::path SplitFile(const std::string& dataset, const std::string& split_name) {
  const char* env = std::getenv("BEVFORGE_SPLITS_DIR");
  const std::filesystem::path dir = env && *env ? env : BEV_SPLITS_DIR;
  return dir / dataset / (split_name + ".txt");
}

}  // namespace bev::pipeline
