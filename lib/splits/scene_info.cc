#include "splits/scene_info.h"

#include <cctype>
#include <set>

namespace bev::splits {

std::vector<std::string> ConditionWordsIn(std::string_view description,
                                          std::span<const std::string> words) {
  // Tokenise on anything not a letter: nuScenes writes "Night, rain, peds".
  std::set<std::string, std::less<>> tokens;
  std::string token;
  for (const char c : description) {
    if (std::isalpha(static_cast<unsigned char>(c))) {
      token.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
    } else if (!token.empty()) {
      tokens.insert(std::move(token));
      token.clear();
    }
  }
  if (!token.empty()) tokens.insert(std::move(token));
  std::vector<std::string> found;
  for (const std::string& word : words)
    if (tokens.count(word)) found.push_back(word);
  return found;
}

}  // namespace bev::splits
