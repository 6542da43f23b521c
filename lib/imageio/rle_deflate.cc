#include "imageio/rle_deflate.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <memory>

// The names follow zlib's deflate.c and trees.c, whose algorithm this is
// (RFC 1951 leaves the encoder's choices open; zlib's are reproduced exactly).
namespace bev::imageio {
namespace {

constexpr int kLiterals = 256;
constexpr int kEndBlock = 256;
constexpr int kLengthCodes = 29;
constexpr int kLCodes = kLiterals + 1 + kLengthCodes;  // 286
constexpr int kDCodes = 30;
constexpr int kBlCodes = 19;
constexpr int kHeapSize = 2 * kLCodes + 1;
constexpr int kMaxBits = 15;
constexpr int kMaxBlBits = 7;
constexpr int kRep3To6 = 16, kRepZero3To10 = 17, kRepZero11To138 = 18;
constexpr std::size_t kMinMatch = 3, kMaxMatch = 258;
// deflate_rle asks fill_window for more input when at most kMaxMatch bytes
// are ahead; fill_window reads until kMinLookahead are, sliding the 64 KB
// window by 32 KB once the position passes kSlideAt. A block whose start
// slid out cannot be stored (zlib has no pointer to its bytes any more).
constexpr std::size_t kMinLookahead = kMaxMatch + kMinMatch + 1;
constexpr std::size_t kWindow = 32768;
constexpr std::size_t kSlideAt = kWindow + (kWindow - kMinLookahead);
// memLevel 8: lit_bufsize 16 384, a block ends at lit_bufsize - 1 symbols.
constexpr std::size_t kSymbolsPerBlock = (std::size_t{1} << (8 + 6)) - 1;

constexpr int kExtraLBits[kLengthCodes] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2,
                                           2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
constexpr int kExtraDBits[kDCodes] = {0, 0, 0, 0, 1, 1, 2, 2,  3,  3,  4,  4,  5,  5,  6,
                                      6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};
constexpr int kExtraBlBits[kBlCodes] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 3, 7};
constexpr std::uint8_t kBlOrder[kBlCodes] = {16, 17, 18, 0, 8,  7, 9,  6, 10, 5,
                                             11, 4,  12, 3, 13, 2, 14, 1, 15};

unsigned ReverseBits(unsigned code, int length) {
  unsigned reversed = 0;
  for (int i = 0; i < length; ++i, code >>= 1) reversed = (reversed << 1) | (code & 1);
  return reversed;
}

// Match length - 3 (0..255) -> length code (0..28) and its base; 258 has its
// own code, 28, though 227 + 31 would also reach it.
struct LengthCodes {
  std::array<std::uint8_t, 256> code{};
  std::array<int, kLengthCodes> base{};
  LengthCodes() {
    int length = 0;
    for (int c = 0; c < kLengthCodes - 1; ++c) {
      base[c] = length;
      for (int n = 0; n < (1 << kExtraLBits[c]); ++n) code[length++] = static_cast<std::uint8_t>(c);
    }
    code[255] = kLengthCodes - 1;
  }
};
const LengthCodes kLength;

// Canonical codes for `len` (trees.c gen_codes), bit-reversed for LSB-first output.
void GenerateCodes(const std::uint16_t* len, int max_code, const std::uint16_t* bl_count,
                   std::uint16_t* code) {
  std::uint16_t next_code[kMaxBits + 1];
  unsigned c = 0;
  for (int bits = 1; bits <= kMaxBits; ++bits) {
    c = (c + bl_count[bits - 1]) << 1;
    next_code[bits] = static_cast<std::uint16_t>(c);
  }
  for (int n = 0; n <= max_code; ++n)
    if (len[n] != 0) code[n] = static_cast<std::uint16_t>(ReverseBits(next_code[len[n]]++, len[n]));
}

// RFC 1951's fixed codes.
struct StaticTrees {
  std::array<std::uint16_t, kLCodes + 2> lcode{}, llen{};
  std::array<std::uint16_t, kDCodes> dcode{}, dlen{};
  StaticTrees() {
    std::uint16_t bl_count[kMaxBits + 1] = {};
    for (int n = 0; n < kLCodes + 2; ++n) {
      llen[n] = n < 144 ? 8 : n < 256 ? 9 : n < 280 ? 7 : 8;
      ++bl_count[llen[n]];
    }
    GenerateCodes(llen.data(), kLCodes + 1, bl_count, lcode.data());
    for (int n = 0; n < kDCodes; ++n) dlen[n] = 5, dcode[n] = static_cast<std::uint16_t>(ReverseBits(n, 5));
  }
};
const StaticTrees kStatic;

// One Huffman tree as trees.c keeps it: frequency and code share a slot, as
// do parent and length, and the build relies on which overwrites which.
template <int kNodes>
struct Tree {
  std::uint16_t freq_or_code[kNodes];
  std::uint16_t dad_or_len[kNodes];
  int max_code = 0;
};

struct TreeKind {
  const std::uint16_t* static_len;  // nullptr for the code-length tree
  const int* extra_bits;
  int extra_base;
  int elems;
  int max_length;
};
const TreeKind kLiteralKind{kStatic.llen.data(), kExtraLBits, kLiterals + 1, kLCodes, kMaxBits};
const TreeKind kDistanceKind{kStatic.dlen.data(), kExtraDBits, 0, kDCodes, kMaxBits};
const TreeKind kBitLengthKind{nullptr, kExtraBlBits, 0, kBlCodes, kMaxBlBits};

// trees.c's build_tree / gen_bitlen / gen_codes, with its heap, its tie rule
// (equal frequencies: the shallower subtree is smaller) and its repair of
// codes longer than max_length; opt_len and static_len are its bit counts.
class TreeBuilder {
 public:
  std::uint64_t opt_len = 0, static_len = 0;

  template <int kNodes>
  void Build(Tree<kNodes>* t, const TreeKind& kind) {
    std::uint16_t* freq = t->freq_or_code;
    std::uint16_t* len = t->dad_or_len;  // also the parent links, until gen_bitlen
    int max_code = -1;
    heap_len_ = 0;
    heap_max_ = kHeapSize;
    for (int n = 0; n < kind.elems; ++n) {
      if (freq[n] != 0) {
        heap_[++heap_len_] = max_code = n;
        depth_[n] = 0;
      } else {
        len[n] = 0;
      }
    }
    // At least two codes, so that one bit can tell them apart.
    while (heap_len_ < 2) {
      const int node = heap_[++heap_len_] = max_code < 2 ? ++max_code : 0;
      freq[node] = 1;
      depth_[node] = 0;
      --opt_len;
      if (kind.static_len != nullptr) static_len -= kind.static_len[node];
    }
    t->max_code = max_code;
    for (int n = heap_len_ / 2; n >= 1; --n) DownHeap(freq, n);
    int node = kind.elems;
    do {
      const int n = heap_[1];
      heap_[1] = heap_[heap_len_--];
      DownHeap(freq, 1);
      const int m = heap_[1];
      heap_[--heap_max_] = n;
      heap_[--heap_max_] = m;
      freq[node] = static_cast<std::uint16_t>(freq[n] + freq[m]);
      depth_[node] = static_cast<std::uint8_t>(std::max(depth_[n], depth_[m]) + 1);
      len[n] = len[m] = static_cast<std::uint16_t>(node);  // dad
      heap_[1] = node++;
      DownHeap(freq, 1);
    } while (heap_len_ >= 2);
    heap_[--heap_max_] = heap_[1];
    GenerateBitLengths(freq, len, max_code, kind);
    GenerateCodes(len, max_code, bl_count_, freq);
  }

 private:
  bool Smaller(const std::uint16_t* freq, int n, int m) const {
    return freq[n] < freq[m] || (freq[n] == freq[m] && depth_[n] <= depth_[m]);
  }
  void DownHeap(const std::uint16_t* freq, int k) {
    const int v = heap_[k];
    int j = k << 1;
    while (j <= heap_len_) {
      if (j < heap_len_ && Smaller(freq, heap_[j + 1], heap_[j])) ++j;
      if (Smaller(freq, v, heap_[j])) break;
      heap_[k] = heap_[j];
      k = j;
      j <<= 1;
    }
    heap_[k] = v;
  }
  void GenerateBitLengths(const std::uint16_t* freq, std::uint16_t* len, int max_code,
                          const TreeKind& kind) {
    std::fill(std::begin(bl_count_), std::end(bl_count_), 0);
    len[heap_[heap_max_]] = 0;  // the root
    int overflow = 0;
    int h = heap_max_ + 1;
    for (; h < kHeapSize; ++h) {
      const int n = heap_[h];
      int bits = len[len[n]] + 1;  // parent's length + 1, over the parent link
      if (bits > kind.max_length) bits = kind.max_length, ++overflow;
      len[n] = static_cast<std::uint16_t>(bits);
      if (n > max_code) continue;  // not a leaf
      ++bl_count_[bits];
      const int xbits = n >= kind.extra_base ? kind.extra_bits[n - kind.extra_base] : 0;
      opt_len += std::uint64_t{freq[n]} * static_cast<unsigned>(bits + xbits);
      if (kind.static_len != nullptr)
        static_len += std::uint64_t{freq[n]} * static_cast<unsigned>(kind.static_len[n] + xbits);
    }
    if (overflow == 0) return;
    do {
      int bits = kind.max_length - 1;
      while (bl_count_[bits] == 0) --bits;
      --bl_count_[bits];
      bl_count_[bits + 1] += 2;
      --bl_count_[kind.max_length];
      overflow -= 2;
    } while (overflow > 0);
    for (int bits = kind.max_length; bits != 0; --bits) {
      int n = bl_count_[bits];
      while (n != 0) {
        const int m = heap_[--h];
        if (m > max_code) continue;
        if (len[m] != bits) {
          opt_len += (static_cast<std::uint64_t>(bits) - len[m]) * freq[m];
          len[m] = static_cast<std::uint16_t>(bits);
        }
        --n;
      }
    }
  }

  int heap_[kHeapSize];
  int heap_len_ = 0, heap_max_ = 0;
  std::uint8_t depth_[kHeapSize];
  std::uint16_t bl_count_[kMaxBits + 1];
};

// LSB-first bits into a buffer sized in advance; Flush after each Put of at
// most 57 bits keeps fewer than 8 bits pending.
class BitWriter {
 public:
  explicit BitWriter(std::uint8_t* p) : p_(p) {}
  void Put(std::uint64_t bits, int n) {
    pending_ |= bits << count_;
    count_ += n;
  }
  void Flush() {
    if constexpr (std::endian::native == std::endian::little) {
      std::memcpy(p_, &pending_, 8);
    } else {
      for (int i = 0; i < 8; ++i) p_[i] = static_cast<std::uint8_t>(pending_ >> (8 * i));
    }
    const int bytes = count_ >> 3;
    p_ += bytes;
    pending_ = bytes == 8 ? 0 : pending_ >> (8 * bytes);
    count_ &= 7;
  }
  // To a byte boundary, padding with zeros (bi_windup).
  void Align() {
    Flush();
    if (count_ > 0) *p_++ = static_cast<std::uint8_t>(pending_);
    pending_ = 0;
    count_ = 0;
  }
  void PutBytes(const std::uint8_t* bytes, std::size_t n) {  // aligned only
    std::memcpy(p_, bytes, n);
    p_ += n;
  }
  std::uint8_t* position() const { return p_; }

 private:
  std::uint8_t* p_;
  std::uint64_t pending_ = 0;
  int count_ = 0;
};

// A block's symbols: a literal byte (< 256) or 256 + match length - 3.
constexpr std::uint16_t kMatch = 256;

class RleDeflater {
 public:
  RleDeflater(std::span<const std::uint8_t> data, std::uint8_t* out) : data_(data), bits_(out) {}

  std::uint8_t* Run() {
    const std::uint8_t* d = data_.data();
    const std::size_t n = data_.size();
    InitBlock();
    std::size_t pos = 0;
    for (;;) {
      if (filled_ - pos <= kMaxMatch) {
        FillWindow(pos);
        if (filled_ == pos) break;
      }
      std::size_t run = 0;
      if (pos > 0 && n - pos >= kMinMatch) {
        const std::uint8_t prev = d[pos - 1];
        if (d[pos] == prev && d[pos + 1] == prev && d[pos + 2] == prev)
          run = kMinMatch + RunOf(d + pos + kMinMatch, prev, std::min(kMaxMatch, n - pos) - kMinMatch);
      }
      if (run >= kMinMatch) {
        const std::size_t length = run - kMinMatch;
        symbols_[num_symbols_++] = static_cast<std::uint16_t>(kMatch + length);
        ++ltree_.freq_or_code[kLiterals + 1 + kLength.code[length]];
        ++dtree_.freq_or_code[0];  // distance 1
        pos += run;
      } else {
        symbols_[num_symbols_++] = d[pos];
        ++ltree_.freq_or_code[d[pos]];
        ++pos;
      }
      if (num_symbols_ == kSymbolsPerBlock) FlushBlock(pos, false);
    }
    FlushBlock(pos, true);
    bits_.Align();
    return bits_.position();
  }

 private:
  // How many of the `limit` bytes at p equal `value`.
  static std::size_t RunOf(const std::uint8_t* p, std::uint8_t value, std::size_t limit) {
    std::size_t k = 0;
    if constexpr (std::endian::native == std::endian::little) {
      const std::uint64_t pattern = value * 0x0101010101010101ull;
      for (; k + 8 <= limit; k += 8) {
        std::uint64_t word;
        std::memcpy(&word, p + k, 8);
        if (const std::uint64_t differ = word ^ pattern; differ != 0)
          return k + static_cast<std::size_t>(std::countr_zero(differ) >> 3);
      }
    }
    while (k < limit && p[k] == value) ++k;
    return k;
  }

  // deflate.c's fill_window, for its effect on what is still in the window.
  void FillWindow(std::size_t pos) {
    const std::size_t n = data_.size();
    do {
      std::size_t more = window_base_ + 2 * kWindow - filled_;
      if (pos - window_base_ >= kSlideAt) {
        window_base_ += kWindow;
        more += kWindow;
      }
      if (filled_ == n) break;
      filled_ += std::min(more, n - filled_);
    } while (filled_ - pos < kMinLookahead && filled_ < n);
  }

  void InitBlock() {
    std::fill(std::begin(ltree_.freq_or_code), std::begin(ltree_.freq_or_code) + kLCodes, 0);
    std::fill(std::begin(dtree_.freq_or_code), std::begin(dtree_.freq_or_code) + kDCodes, 0);
    std::fill(std::begin(bltree_.freq_or_code), std::begin(bltree_.freq_or_code) + kBlCodes, 0);
    ltree_.freq_or_code[kEndBlock] = 1;
    builder_.opt_len = builder_.static_len = 0;
    num_symbols_ = 0;
  }

  // trees.c's _tr_flush_block: the smallest of stored, fixed and dynamic by
  // zlib's estimate, ties to stored, then fixed.
  void FlushBlock(std::size_t pos, bool last) {
    builder_.Build(&ltree_, kLiteralKind);
    builder_.Build(&dtree_, kDistanceKind);
    const int max_blindex = BuildBitLengthTree();
    std::uint64_t opt_lenb = (builder_.opt_len + 3 + 7) >> 3;
    const std::uint64_t static_lenb = (builder_.static_len + 3 + 7) >> 3;
    if (static_lenb <= opt_lenb) opt_lenb = static_lenb;
    const std::size_t stored_len = pos - block_start_;
    const bool in_window = block_start_ >= window_base_;
    if (stored_len + 4 <= opt_lenb && in_window) {
      bits_.Put(last ? 1 : 0, 3);
      bits_.Align();
      const std::uint8_t header[4] = {
          static_cast<std::uint8_t>(stored_len), static_cast<std::uint8_t>(stored_len >> 8),
          static_cast<std::uint8_t>(~stored_len), static_cast<std::uint8_t>(~stored_len >> 8)};
      bits_.PutBytes(header, 4);
      bits_.PutBytes(data_.data() + block_start_, stored_len);
    } else if (static_lenb == opt_lenb) {
      bits_.Put((1 << 1) + (last ? 1 : 0), 3);
      CompressBlock(kStatic.lcode.data(), kStatic.llen.data(), kStatic.dcode.data(),
                    kStatic.dlen.data());
    } else {
      bits_.Put((2 << 1) + (last ? 1 : 0), 3);
      SendAllTrees(ltree_.max_code + 1, dtree_.max_code + 1, max_blindex + 1);
      CompressBlock(ltree_.freq_or_code, ltree_.dad_or_len, dtree_.freq_or_code,
                    dtree_.dad_or_len);
    }
    bits_.Flush();
    block_start_ = pos;
    InitBlock();
  }

  // trees.c's scan_tree and send_tree are one walk: the code-length codes
  // (0-15 a length, 16 a repeat of the last, 17 and 18 runs of zeros) that
  // run-length code a tree's lengths up to max_code, each passed to
  // emit(code, extra_bits, extra_value). It relies on the guard length 0xffff
  // after max_code that ScanTree sets.
  template <typename Emit>
  static void ForEachLengthCode(const std::uint16_t* len, int max_code, Emit emit) {
    int prevlen = -1, nextlen = len[0], count = 0;
    int max_count = 7, min_count = 4;
    if (nextlen == 0) max_count = 138, min_count = 3;
    for (int n = 0; n <= max_code; ++n) {
      const int curlen = nextlen;
      nextlen = len[n + 1];
      if (++count < max_count && curlen == nextlen) continue;
      if (count < min_count) {
        for (int k = 0; k < count; ++k) emit(curlen, 0, 0);
      } else if (curlen != 0) {
        if (curlen != prevlen) {
          emit(curlen, 0, 0);
          --count;
        }
        emit(kRep3To6, 2, count - 3);
      } else if (count <= 10) {
        emit(kRepZero3To10, 3, count - 3);
      } else {
        emit(kRepZero11To138, 7, count - 11);
      }
      count = 0;
      prevlen = curlen;
      if (nextlen == 0) max_count = 138, min_count = 3;
      else if (curlen == nextlen) max_count = 6, min_count = 3;
      else max_count = 7, min_count = 4;
    }
  }

  // The code-length code frequencies of one tree (scan_tree); sets the guard.
  template <int kNodes>
  void ScanTree(Tree<kNodes>* t) {
    t->dad_or_len[t->max_code + 1] = 0xffff;
    std::uint16_t* blfreq = bltree_.freq_or_code;
    ForEachLengthCode(t->dad_or_len, t->max_code, [blfreq](int code, int, int) { ++blfreq[code]; });
  }

  // One tree's lengths in the code-length codes (send_tree).
  template <int kNodes>
  void SendTree(const Tree<kNodes>& t, int max_code) {
    const std::uint16_t* blcode = bltree_.freq_or_code;
    const std::uint16_t* bllen = bltree_.dad_or_len;
    ForEachLengthCode(t.dad_or_len, max_code, [&](int code, int extra_bits, int extra) {
      bits_.Put(blcode[code], bllen[code]);
      bits_.Put(static_cast<unsigned>(extra), extra_bits);
      bits_.Flush();
    });
  }

  int BuildBitLengthTree() {
    ScanTree(&ltree_);
    ScanTree(&dtree_);
    builder_.Build(&bltree_, kBitLengthKind);
    int max_blindex = kBlCodes - 1;
    for (; max_blindex >= 3; --max_blindex)
      if (bltree_.dad_or_len[kBlOrder[max_blindex]] != 0) break;
    builder_.opt_len += 3 * (static_cast<std::uint64_t>(max_blindex) + 1) + 5 + 5 + 4;
    return max_blindex;
  }

  void SendAllTrees(int lcodes, int dcodes, int blcodes) {
    bits_.Put(static_cast<unsigned>(lcodes - 257), 5);
    bits_.Put(static_cast<unsigned>(dcodes - 1), 5);
    bits_.Put(static_cast<unsigned>(blcodes - 4), 4);
    bits_.Flush();
    for (int rank = 0; rank < blcodes; ++rank) {
      bits_.Put(bltree_.dad_or_len[kBlOrder[rank]], 3);
      bits_.Flush();
    }
    SendTree(ltree_, lcodes - 1);
    SendTree(dtree_, dcodes - 1);
  }

  // The block's symbols in the given codes, then end-of-block: one table of
  // every symbol's bits (a match's length code, extra bits and distance-1
  // code, <= 35 bits), so that no branch tells literals from matches.
  void CompressBlock(const std::uint16_t* lcode, const std::uint16_t* llen,
                     const std::uint16_t* dcode, const std::uint16_t* dlen) {
    std::uint64_t symbol_bits[kLiterals + 256];
    std::uint8_t symbol_count[kLiterals + 256];
    for (int literal = 0; literal < kLiterals; ++literal) {
      symbol_bits[literal] = lcode[literal];
      symbol_count[literal] = static_cast<std::uint8_t>(llen[literal]);
    }
    for (int length = 0; length < 256; ++length) {
      const int code = kLength.code[length];
      const int symbol = kLiterals + 1 + code;
      const int extra = kExtraLBits[code];
      std::uint64_t bits = 0;
      int count = 0;
      if (llen[symbol] != 0 && llen[symbol] <= kMaxBits) {  // else unused (or scan_tree's guard)
        bits = lcode[symbol];
        count = llen[symbol];
        if (extra != 0)  // (258's code has none: its offset from base is not sent)
          bits |= static_cast<std::uint64_t>(length - kLength.base[code]) << count;
        count += extra;
        bits |= static_cast<std::uint64_t>(dcode[0]) << count;
        count += dlen[0];
      }
      symbol_bits[kMatch + length] = bits;
      symbol_count[kMatch + length] = static_cast<std::uint8_t>(count);
    }
    for (std::size_t i = 0; i < num_symbols_; ++i) {
      const std::uint16_t s = symbols_[i];
      bits_.Put(symbol_bits[s], symbol_count[s]);
      bits_.Flush();
    }
    bits_.Put(lcode[kEndBlock], llen[kEndBlock]);
  }

  std::span<const std::uint8_t> data_;
  BitWriter bits_;
  std::size_t filled_ = 0, window_base_ = 0, block_start_ = 0;
  std::uint16_t symbols_[kSymbolsPerBlock];
  std::size_t num_symbols_ = 0;
  Tree<kHeapSize> ltree_{};
  Tree<2 * kDCodes + 1> dtree_{};
  Tree<2 * kBlCodes + 1> bltree_{};
  TreeBuilder builder_;
};

}  // namespace

void DeflateRleLikeZlib(std::span<const std::uint8_t> data, std::vector<std::uint8_t>* out) {
  // At most: every block fixed-coded at 9 bits a byte, with its 3-bit header
  // and 7-bit end code, plus a stored block's 5 bytes and 8 bytes of slack
  // for the writer's word stores. Written to a per-thread buffer that is not
  // zero-filled (a vector's resize would clear 1.1 times the input per call).
  const std::size_t blocks = data.size() / kSymbolsPerBlock + 2;
  const std::size_t bound = data.size() + data.size() / 8 + 8 * blocks + 16;
  thread_local std::unique_ptr<std::uint8_t[]> buffer;
  thread_local std::size_t capacity = 0;
  if (capacity < bound) {
    buffer.reset(new std::uint8_t[bound]);
    capacity = bound;
  }
  RleDeflater deflater(data, buffer.get());  // ~36 KB of stack; only the trees are zeroed
  const std::uint8_t* end = deflater.Run();
  out->insert(out->end(), static_cast<const std::uint8_t*>(buffer.get()), end);
}

}  // namespace bev::imageio
