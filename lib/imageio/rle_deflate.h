#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace bev::imageio {

// Appends to `out` the raw deflate stream (RFC 1951, no zlib header or
// trailer) that zlib 1.2.13 (Debian 12's, which the tests compare with)
// writes for `data` given to deflate() in one call with Z_FINISH, on a stream
// made by deflateInit2(level 1-9, Z_DEFLATED, -15, memLevel 8, Z_RLE): the
// same bytes. Z_RLE is a fixed algorithm: greedy
// runs of the previous byte (distance 1, 3-258 bytes), a block every 16 383
// symbols, each block stored, fixed-code or dynamic by zlib's own size
// estimate, its Huffman codes built by zlib's heap with its tie rule and length
// limit. Reproduced here because label PNGs must keep libpng's bytes, and
// zlib's general-purpose loops were a fifth of a camera label's cost. Tests
// and a fuzz target compare the output with zlib's.
void DeflateRleLikeZlib(std::span<const std::uint8_t> data, std::vector<std::uint8_t>* out);

}  // namespace bev::imageio
