#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace bev::dataset::nuscenes {

// A nuScenes record token (32 lowercase hex characters) held as 16 bytes.
// The all-zero value stands for "no token" (the "" of prev/next at chain ends);
// no real token is all zeros.
struct Token {
  std::uint64_t hi = 0;
  std::uint64_t lo = 0;

  bool IsNull() const { return hi == 0 && lo == 0; }
  // The 32-char lowercase hex form; "" for the null token.
  std::string Hex() const;
  // nullopt unless `text` is exactly 32 lowercase hex characters.
  static std::optional<Token> FromHex(std::string_view text);

  friend bool operator==(const Token&, const Token&) = default;
  friend auto operator<=>(const Token&, const Token&) = default;
};

// Index of a record in its table; kNone for "absent".
using Index = std::uint32_t;
inline constexpr Index kNone = 0xFFFFFFFFu;

// Token -> record index, open addressing with linear probing: a 2.6 M-entry
// table costs ~24 bytes per slot and no per-entry allocation.
class TokenIndex {
 public:
  TokenIndex() = default;
  explicit TokenIndex(std::size_t expected) { Reserve(expected); }
  void Reserve(std::size_t expected);
  // False when `token` is already present (a duplicate record).
  bool Insert(const Token& token, Index index);
  // kNone when absent.
  Index Find(const Token& token) const;
  std::size_t size() const { return size_; }

 private:
  struct Slot {
    Token token;
    Index index = kNone;
  };
  void Grow();
  std::size_t SlotOf(const Token& token) const;

  std::vector<Slot> slots_;
  std::size_t size_ = 0;
};

}  // namespace bev::dataset::nuscenes
