#include "dataset/nuscenes/token.h"

#include <array>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/check.h"
#include "dataset/nuscenes/json_records.h"

namespace bev::dataset::nuscenes {
namespace {

#if !defined(__SSE2__)
// Digit value of each byte, 0xFF for non-digits: a table beats branches when
// millions of tokens are parsed.
constexpr std::array<std::uint8_t, 256> MakeHexTable() {
  std::array<std::uint8_t, 256> table{};
  for (auto& v : table) v = 0xFF;
  for (int c = '0'; c <= '9'; ++c) table[c] = static_cast<std::uint8_t>(c - '0');
  for (int c = 'a'; c <= 'f'; ++c) table[c] = static_cast<std::uint8_t>(c - 'a' + 10);
  return table;
}
constexpr std::array<std::uint8_t, 256> kHexValue = MakeHexTable();
#endif

// Sixteen hex digits; false if any is not a lowercase hex digit.
bool ParseHalf(const char* text, std::uint64_t* out) {
#if defined(__SSE2__)
  // In one SSE2 register (every x86-64 has it): a byte table loop over the
  // 61 k tokens of a bench city's tables was an eighth of their parse, this
  // is a third of that. Signed compares: bytes >= 0x80 (negative) fail the
  // lower bounds.
  const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(text));
  const __m128i digit = _mm_and_si128(_mm_cmpgt_epi8(c, _mm_set1_epi8('0' - 1)),
                                      _mm_cmplt_epi8(c, _mm_set1_epi8('9' + 1)));
  const __m128i letter = _mm_and_si128(_mm_cmpgt_epi8(c, _mm_set1_epi8('a' - 1)),
                                       _mm_cmplt_epi8(c, _mm_set1_epi8('f' + 1)));
  const bool ok = _mm_movemask_epi8(_mm_or_si128(digit, letter)) == 0xFFFF;
  const __m128i nibbles =
      _mm_add_epi8(_mm_and_si128(c, _mm_set1_epi8(0x0F)), _mm_and_si128(letter, _mm_set1_epi8(9)));
  // 16-bit lane k holds digits 2k (low byte) and 2k + 1: its low byte
  // becomes digit 2k << 4 | digit 2k + 1; packed, byte k is that pair.
  const __m128i pairs = _mm_or_si128(_mm_slli_epi16(nibbles, 4), _mm_srli_epi16(nibbles, 8));
  const __m128i packed = _mm_packus_epi16(_mm_and_si128(pairs, _mm_set1_epi16(0xFF)), _mm_setzero_si128());
  *out = __builtin_bswap64(static_cast<std::uint64_t>(_mm_cvtsi128_si64(packed)));  // digit 0 highest
  return ok;
#else
  std::uint64_t value = 0;
  std::uint8_t bad = 0;
  for (int i = 0; i < 16; ++i) {
    const std::uint8_t digit = kHexValue[static_cast<unsigned char>(text[i])];
    bad |= digit;  // 0xFF sets bit 7..4, which no digit sets
    value = (value << 4) | (digit & 0xF);
  }
  *out = value;
  return (bad & 0xF0) == 0;
#endif
}

std::uint64_t Mix(std::uint64_t x) {
  // splitmix64 finaliser: tokens are random hex already, but synthetic ones
  // (md5 of a counter) need no trust in that.
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace

std::string Token::Hex() const {
  if (IsNull()) return std::string();
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string text(32, '0');
  for (int i = 0; i < 16; ++i) {
    text[i] = kDigits[(hi >> (60 - 4 * i)) & 0xF];
    text[16 + i] = kDigits[(lo >> (60 - 4 * i)) & 0xF];
  }
  return text;
}

std::optional<Token> Token::FromHex(std::string_view text) {
  if (text.size() != 32) return std::nullopt;
  Token token;
  if (!ParseHalf(text.data(), &token.hi) || !ParseHalf(text.data() + 16, &token.lo))
    return std::nullopt;
  if (token.IsNull()) return std::nullopt;  // reserved for "no token"
  return token;
}

void TokenIndex::Reserve(std::size_t expected) {
  std::size_t capacity = 16;
  while (capacity < 2 * expected) capacity *= 2;
  if (capacity <= slots_.size()) return;
  std::vector<Slot> old = std::move(slots_);
  slots_ = std::vector<Slot>();
  internal::ReserveHuge(&slots_, capacity);  // random access: huge pages cut TLB misses too
  slots_.assign(capacity, Slot{});
  size_ = 0;
  for (const Slot& slot : old)
    if (slot.index != kNone) Insert(slot.token, slot.index);
}

void TokenIndex::Grow() { Reserve(slots_.empty() ? 8 : slots_.size()); }

std::size_t TokenIndex::SlotOf(const Token& token) const {
  return Mix(token.hi ^ Mix(token.lo)) & (slots_.size() - 1);
}

bool TokenIndex::Insert(const Token& token, Index index) {
  BEV_CHECK(index != kNone && !token.IsNull());
  if (2 * (size_ + 1) > slots_.size()) Grow();
  for (std::size_t i = SlotOf(token);; i = (i + 1) & (slots_.size() - 1)) {
    Slot& slot = slots_[i];
    if (slot.index == kNone) {
      slot = Slot{token, index};
      ++size_;
      return true;
    }
    if (slot.token == token) return false;
  }
}

Index TokenIndex::Find(const Token& token) const {
  if (slots_.empty() || token.IsNull()) return kNone;
  for (std::size_t i = SlotOf(token);; i = (i + 1) & (slots_.size() - 1)) {
    const Slot& slot = slots_[i];
    if (slot.index == kNone) return kNone;
    if (slot.token == token) return slot.index;
  }
}

}  // namespace bev::dataset::nuscenes
