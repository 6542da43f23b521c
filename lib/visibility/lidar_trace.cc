#include "visibility/lidar_trace.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <bit>
#include <cstring>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "core/check.h"

// The trace's code is compiled twice: for x86-64's baseline (SSE2, four
// floats a step) and for AVX2 (eight), which runs where the CPU has it. Only its own
// functions take the AVX2 target; the library code they call is the same in
// both. Both do the same IEEE operations in the same order (no FMA: AVX2
// alone enables no contraction; -fno-math-errno and -fno-trapping-math, see
// lib/CMakeLists.txt, change no result), so they give the same bits:
// TraceCodeTest holds them to it.
//
// The AVX2 copy is a target region, not a file built with -mavx2: a file
// with -mavx2 would see Eigen's vectorisation macros (its fixed-size types
// would change alignment under the other files' feet) and would emit
// out-of-line copies of shared inline functions that the linker may pick for
// the whole program, also on CPUs without AVX2.
namespace bev::visibility {
namespace {

// ObservedMask without its check, for the baseline. (The same code compiled
// for AVX2 measured slower, BM_ObservedMaskPerCamera 36 -> 40 us before the
// walk interleaved rows; the AVX2 trace has its own, avx2::ReadObserved.)
Mask ReadObserved(const ObservationGrid& grid, const GridSpec& spec, const geom::Affine2& world_from_bev,
                  CellPoint point, std::span<const ColumnSpan> cells_read = {}) {
  Mask mask(spec, 0);
  const std::uint8_t* observed = grid.observed.data();
  std::uint8_t* out = mask.data();
  ForEachSampledCell(grid, spec, world_from_bev, point, cells_read,
                     [out, observed](std::size_t index, std::size_t cell) { out[index] = observed[cell]; });
  return mask;
}

// Per row of `grid` (already placed, sized), the half-open column span
// [lo, hi) holding every cell that ForEachSampledGridCell of one of `sampled`
// visits in that row, or lo >= hi where none does: per sampled grid, the
// parallelogram of its cells' points (in grid cells) clipped to the row, 0.01
// of a cell wider on every side (the walk's running sums drift from it by
// far less, and the clip's own rounding is of the same order), then the hull
// of the grids' spans. The whole parallelogram also where cells_read reads
// less: a rig's six fields of view reach its grids' far corners, so a row's
// hull stays the same (a polygon through the read spans measured no fewer
// cells classified, and cost more to clip).
void SampledRowSpans(const ObservationGrid& grid, std::span<const SampledGrid> sampled,
                     std::vector<int>* lo, std::vector<int>* hi) {
  const int size = grid.size;
  lo->assign(size, size);
  hi->assign(size, 0);
  constexpr double kMargin = 0.01;
  const double inv_res = 1.0 / grid.resolution_m;
  for (const SampledGrid& g : sampled) {
    if (g.spec.rows <= 0 || g.spec.cols <= 0) continue;
    const double offset = g.point == CellPoint::kCenter ? 0.5 : 0.0;
    const Eigen::Vector2d first = g.world_from_bev(
        geom::Point2(g.spec.x_min_m + offset * g.spec.resolution_m, g.spec.z_min_m + offset * g.spec.resolution_m));
    const Eigen::Vector2d p00((first.x() - grid.x_min_m) * inv_res, (first.y() - grid.y_min_m) * inv_res);
    const Eigen::Vector2d along_row = g.world_from_bev.linear.col(0) * (g.spec.resolution_m * inv_res * (g.spec.cols - 1));
    const Eigen::Vector2d along_col = g.world_from_bev.linear.col(1) * (g.spec.resolution_m * inv_res * (g.spec.rows - 1));
    const std::array<Eigen::Vector2d, 4> corner = {p00, p00 + along_row, p00 + along_row + along_col,
                                                   p00 + along_col};
    double y_min = corner[0].y(), y_max = y_min;
    for (const Eigen::Vector2d& c : corner) y_min = std::min(y_min, c.y()), y_max = std::max(y_max, c.y());
    if (!(y_min <= y_max)) continue;  // NaN
    const int row_begin = std::max(0, static_cast<int>(std::floor(std::max(y_min - kMargin, -1.0))));
    const int row_end = std::min(size, static_cast<int>(std::floor(std::min(y_max + kMargin, size + 1.0))) + 1);
    // Per edge: start, run and the inverse of its rise (0 for a level edge).
    std::array<double, 4> inv_dy, dx;
    for (int e = 0; e < 4; ++e) {
      const double dy = corner[(e + 1) % 4].y() - corner[e].y();
      inv_dy[e] = dy == 0 ? 0 : 1 / dy;
      dx[e] = corner[(e + 1) % 4].x() - corner[e].x();
    }
    for (int row = row_begin; row < row_end; ++row) {
      const double band_lo = row - kMargin, band_hi = row + 1 + kMargin;
      double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo;
      for (int e = 0; e < 4; ++e) {  // each edge clipped to the band
        const Eigen::Vector2d& a = corner[e];
        double t0 = 0, t1 = 1;
        if (inv_dy[e] == 0) {
          if (a.y() < band_lo || a.y() > band_hi) continue;
        } else {
          double ta = (band_lo - a.y()) * inv_dy[e], tb = (band_hi - a.y()) * inv_dy[e];
          if (ta > tb) std::swap(ta, tb);
          t0 = std::max(t0, ta), t1 = std::min(t1, tb);
          if (t0 > t1) continue;
        }
        const double xa = a.x() + t0 * dx[e], xb = a.x() + t1 * dx[e];
        x_lo = std::min({x_lo, xa, xb}), x_hi = std::max({x_hi, xa, xb});
      }
      if (!(x_lo <= x_hi)) continue;
      const int col_lo = static_cast<int>(std::floor(std::clamp(x_lo - kMargin, 0.0, double(size))));
      const int col_hi = static_cast<int>(std::floor(std::clamp(x_hi + kMargin, -1.0, size - 1.0))) + 1;
      (*lo)[row] = std::min((*lo)[row], col_lo);
      (*hi)[row] = std::max((*hi)[row], col_hi);
    }
  }
}

// Cell states of the shadow rule.
constexpr std::uint8_t kUndecided = 0;
constexpr std::uint8_t kSeen = 1;
constexpr std::uint8_t kHidden = 2;  // by the keyframe: no earlier sweep may undo it
// Added to a state by the keyframe's cell loop: the bin has more hidden
// ranges than its first, still to be tested.
constexpr std::uint8_t kMoreRanges = 4;

// A cell centre's y: per cell, or one for a row.
inline float CentreY(const float* centre_y, std::size_t k) { return centre_y[k]; }
inline float CentreY(float centre_y, std::size_t) { return centre_y; }

// Per azimuth bin, in 8 bytes so that one load (one gather lane) fetches it:
// its first hidden range [start2, end2) (squared cells, both >= 0) with two
// flags in their sign bits: start2's set when a cell outside the range is
// seen (the bin is known), end2's when the bin has more ranges than its
// first. The magnitudes are the ranges' own bits.
struct FirstRange {
  float start2, end2;
};
// With `second` too: per bin its second hidden range ({0, 0}: none), the
// sign of whose end2 flags more ranges than two; first's end2 flag is then
// unused. Real sweeps (trees, poles, parked cars) give most bins two or
// more ranges, and then nearly every cell fell to the per-cell loop over the
// rest (KeyframeProfiles chooses).
struct FirstRanges {
  const FirstRange* bins;
  const FirstRange* second = nullptr;
};

// A cell's state outside its bin's first range, from the two sign flags:
// kSeen or kUndecided, plus kMoreRanges.
inline std::int32_t OutsideState(const FirstRange& r) {
  return (std::signbit(r.start2) ? kSeen : kUndecided) | (std::signbit(r.end2) ? kMoreRanges : 0);
}

// The trace's one per-cell loop that the compiler does not vectorise by
// itself (its loads are indexed by bin): n cells with centres (centre_x[k],
// CentreY(centre_y, k)) in grid cells and bins[k], against their bin's first
// hidden range, from the sensor at (fox, foy): kHidden inside it, else the
// bin's OutsideState, into out[k]. Returns the OR of the states. Written
// out for each instruction set; every version does the same IEEE operations
// and compares (no FMA), so all give the same bits.
template <typename CentreYs>
std::int32_t FirstRangeStatesScalar(const FirstRanges& first, float fox, float foy,
                                    const float* centre_x, CentreYs centre_y, std::size_t n,
                                    const int* bins, std::uint8_t* out) {
  std::int32_t any = 0;
  if (first.second != nullptr) {
    for (std::size_t k = 0; k < n; ++k) {
      const float dx = centre_x[k] - fox, dy = CentreY(centre_y, k) - foy;
      const float range2 = dx * dx + dy * dy;
      const FirstRange& r = first.bins[bins[k]];
      const FirstRange& q = first.second[bins[k]];
      // Selected with masks, as below (of ints: & of bools reads as a typo to clang).
      const std::int32_t in_first = std::int32_t{range2 >= std::abs(r.start2)} & std::int32_t{range2 < std::abs(r.end2)};
      const std::int32_t in_second = std::int32_t{range2 >= std::abs(q.start2)} & std::int32_t{range2 < std::abs(q.end2)};
      const std::int32_t hidden = -(in_first | in_second);
      const std::int32_t outside =
          (std::signbit(r.start2) ? kSeen : kUndecided) | (std::signbit(q.end2) ? kMoreRanges : 0);
      const std::int32_t state = (outside & ~hidden) | (kHidden & hidden);
      any |= state;
      out[k] = static_cast<std::uint8_t>(state);
    }
    return any;
  }
  for (std::size_t k = 0; k < n; ++k) {
    const float dx = centre_x[k] - fox, dy = CentreY(centre_y, k) - foy;
    const float range2 = dx * dx + dy * dy;
    const FirstRange& r = first.bins[bins[k]];
    // Selected with masks: as a branch, it mispredicts at every shadow's edge.
    const std::int32_t hidden = -(std::int32_t{range2 >= std::abs(r.start2)} & std::int32_t{range2 < std::abs(r.end2)});
    const std::int32_t state = (OutsideState(r) & ~hidden) | (kHidden & hidden);
    any |= state;
    out[k] = static_cast<std::uint8_t>(state);
  }
  return any;
}

}  // namespace

namespace baseline {
namespace {
// RankSort's lanes: one SSE2 register of floats.
constexpr std::size_t kRankLanes = 4;
// Whether a register holds eight floats (UniteWindowsInStartOrder's step of
// eight windows: in two halves it measured slower than one at a time, so here
// the step is off, and LaneBits, which the shared code names, is not called).
constexpr bool kEightFloatLanes = false;
// Bit l set where lane l of `lanes` (0 or -1) is.
unsigned LaneBits(const std::int32_t (&lanes)[8]) {
  unsigned bits = 0;
  for (int l = 0; l < 8; ++l) bits |= static_cast<unsigned>(lanes[l] != 0) << l;
  return bits;
}
template <typename CentreYs>
std::int32_t FirstRangeStates(const FirstRanges& first, float fox, float foy, const float* centre_x,
                              CentreYs centre_y, std::size_t n, const int* bins, std::uint8_t* out) {
  return FirstRangeStatesScalar(first, fox, foy, centre_x, centre_y, n, bins, out);
}
}  // namespace
#include "visibility/lidar_trace_kernels.inc"
}  // namespace baseline

#if defined(__x86_64__)
#define BEV_TRACE_HAS_AVX2 1
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2")
#endif
namespace avx2 {
namespace {
// RankSort's lanes: one AVX2 register of floats.
constexpr std::size_t kRankLanes = 8;
constexpr bool kEightFloatLanes = true;
unsigned LaneBits(const std::int32_t (&lanes)[8]) {  // as the baseline's
  __m256 all;
  std::memcpy(&all, lanes, sizeof all);
  return static_cast<unsigned>(_mm256_movemask_ps(all));
}
// ReadObserved's four-row step (ForEachSampledGridCell): the four rows'
// sums side by side in two registers, the same additions and truncations
// lane by lane, and the cells' indices computed four at a time; only the
// loads and stores stay scalar (AVX2's gathers measured slower).
struct IndexFourRows {
  const std::uint8_t* observed;
  int size;
  std::uint8_t* out;

  template <typename Visit>
  void operator()(std::array<SampledRowWalk, 4>& rows, double dgx, double dgy, Visit&) const {
    __m256d gx = _mm256_setr_pd(rows[0].gx, rows[1].gx, rows[2].gx, rows[3].gx);
    __m256d gy = _mm256_setr_pd(rows[0].gy, rows[1].gy, rows[2].gy, rows[3].gy);
    const __m256d step_x = _mm256_set1_pd(dgx), step_y = _mm256_set1_pd(dgy);
    const __m128i stride = _mm_set1_epi32(size);
    std::uint8_t* const out0 = out + rows[0].row_start;
    std::uint8_t* const out1 = out + rows[1].row_start;
    std::uint8_t* const out2 = out + rows[2].row_start;
    std::uint8_t* const out3 = out + rows[3].row_start;
    // The four rows' columns as one run [lo, hi): the columns before it only
    // add; afterwards each row's cells outside its own span are set back to 0
    // (the rows lie wholly inside the trace, so every index is valid).
    int lo = rows[0].begin, hi = rows[0].end;
    for (const SampledRowWalk& r : rows) lo = std::min(lo, r.begin), hi = std::max(hi, r.end);
    for (int col = 0; col < lo; ++col) {
      gx = _mm256_add_pd(gx, step_x);
      gy = _mm256_add_pd(gy, step_y);
    }
    alignas(16) std::int32_t index[4];
    for (int col = lo; col < hi; ++col) {
      _mm_store_si128(reinterpret_cast<__m128i*>(index),
                      _mm_add_epi32(_mm_mullo_epi32(_mm256_cvttpd_epi32(gy), stride), _mm256_cvttpd_epi32(gx)));
      gx = _mm256_add_pd(gx, step_x);
      gy = _mm256_add_pd(gy, step_y);
      out0[col] = observed[index[0]];
      out1[col] = observed[index[1]];
      out2[col] = observed[index[2]];
      out3[col] = observed[index[3]];
    }
    for (const SampledRowWalk& r : rows) {
      std::fill(out + r.row_start + lo, out + r.row_start + r.begin, std::uint8_t{0});
      std::fill(out + r.row_start + r.end, out + r.row_start + hi, std::uint8_t{0});
    }
  }
};

// ReadObserved for the AVX2 trace: the baseline's walk, its four-row steps
// as IndexFourRows.
Mask ReadObserved(const ObservationGrid& grid, const GridSpec& spec, const geom::Affine2& world_from_bev,
                  CellPoint point, std::span<const ColumnSpan> cells_read = {}) {
  Mask mask(spec, 0);
  const std::uint8_t* observed = grid.observed.data();
  std::uint8_t* out = mask.data();
  const std::size_t size = static_cast<std::size_t>(grid.size);
  ForEachSampledGridCell(
      grid, spec, world_from_bev, point, cells_read,
      [out, observed, size](std::size_t index, int col, int row) {
        out[index] = observed[static_cast<std::size_t>(row) * size + static_cast<std::size_t>(col)];
      },
      IndexFourRows{observed, grid.size, out});
  return mask;
}

// Eight cells a step: their bins' FirstRange loaded as two 4-lane 64-bit
// vectors (lanes (start2, end2) of cells 0-3 and of 4-7) and split into the
// starts and the ends (the shuffle works per 128-bit half: 0 1 4 5 | 2 3 6
// 7, which the permute puts back), the states narrowed to bytes. The loads
// are scalar: AVX2's gathers are microcoded on AMD, and two of them made the
// trace 14 % slower there (BM_TraceObservations).
template <typename CentreYs>
std::int32_t FirstRangeStates(const FirstRanges& first, float fox, float foy, const float* centre_x,
                              CentreYs centre_y, std::size_t n, const int* bins, std::uint8_t* out) {
  const __m256 origin_x = _mm256_set1_ps(fox);
  const __m256i hidden_state = _mm256_set1_epi32(kHidden);
  const __m256 magnitude = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256i seen = _mm256_set1_epi32(kSeen), more_ranges = _mm256_set1_epi32(kMoreRanges);
  const auto* pairs = reinterpret_cast<const long long*>(first.bins);
  const auto* second_pairs = reinterpret_cast<const long long*>(first.second);
  __m256i any = _mm256_setzero_si256();
  std::size_t k = 0;
  // The two (start2, end2) vectors of eight cells' bins in `table`, as the
  // cells' starts and ends.
  const auto load = [bins](const long long* table, std::size_t at, __m256* starts, __m256* ends) {
    const __m256 low = _mm256_castsi256_ps(
        _mm256_setr_epi64x(table[bins[at]], table[bins[at + 1]], table[bins[at + 2]], table[bins[at + 3]]));
    const __m256 high = _mm256_castsi256_ps(
        _mm256_setr_epi64x(table[bins[at + 4]], table[bins[at + 5]], table[bins[at + 6]], table[bins[at + 7]]));
    *starts = _mm256_castpd_ps(
        _mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(low, high, _MM_SHUFFLE(2, 0, 2, 0))), 0xd8));
    *ends = _mm256_castpd_ps(
        _mm256_permute4x64_pd(_mm256_castps_pd(_mm256_shuffle_ps(low, high, _MM_SHUFFLE(3, 1, 3, 1))), 0xd8));
  };
  // Eight cells' squared ranges from the sensor.
  const auto range2_at = [&](std::size_t at) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(centre_x + at), origin_x);
    __m256 dy;
    if constexpr (std::is_same_v<CentreYs, float>)
      dy = _mm256_set1_ps(centre_y - foy);
    else
      dy = _mm256_sub_ps(_mm256_loadu_ps(centre_y + at), _mm256_set1_ps(foy));
    return _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
  };
  const auto inside = [magnitude](__m256 range2, __m256 start2, __m256 end2) {
    return _mm256_and_ps(_mm256_cmp_ps(range2, _mm256_and_ps(start2, magnitude), _CMP_GE_OQ),
                         _mm256_cmp_ps(range2, _mm256_and_ps(end2, magnitude), _CMP_LT_OQ));
  };
  // kHidden where `hidden`, else the state from the two sign flags (the
  // known flag of `starts`, the more-ranges flag of `ends`), into out.
  const auto store = [&](std::size_t at, __m256 hidden, __m256 starts, __m256 ends) {
    const __m256i outside =
        _mm256_or_si256(_mm256_and_si256(_mm256_srai_epi32(_mm256_castps_si256(starts), 31), seen),
                        _mm256_and_si256(_mm256_srai_epi32(_mm256_castps_si256(ends), 31), more_ranges));
    const __m256i state = _mm256_blendv_epi8(outside, hidden_state, _mm256_castps_si256(hidden));
    any = _mm256_or_si256(any, state);
    // States are 0..7: two unsigned-saturating packs keep them.
    const __m128i words = _mm_packus_epi32(_mm256_castsi256_si128(state), _mm256_extracti128_si256(state, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(out + at), _mm_packus_epi16(words, words));
  };
  for (; second_pairs != nullptr && k + 8 <= n; k += 8) {
    const __m256 range2 = range2_at(k);
    __m256 start2, end2, second_start2, second_end2;
    load(pairs, k, &start2, &end2);
    load(second_pairs, k, &second_start2, &second_end2);
    store(k, _mm256_or_ps(inside(range2, start2, end2), inside(range2, second_start2, second_end2)), start2,
          second_end2);
  }
  for (; second_pairs == nullptr && k + 8 <= n; k += 8) {
    const __m256 range2 = range2_at(k);
    __m256 start2, end2;
    load(pairs, k, &start2, &end2);
    store(k, inside(range2, start2, end2), start2, end2);
  }
  const __m128i any4 = _mm_or_si128(_mm256_castsi256_si128(any), _mm256_extracti128_si256(any, 1));
  const __m128i any2 = _mm_or_si128(any4, _mm_unpackhi_epi64(any4, any4));
  const std::int32_t lanes = _mm_cvtsi128_si32(_mm_or_si128(any2, _mm_srli_epi64(any2, 32)));
  if constexpr (std::is_same_v<CentreYs, float>)
    return lanes | FirstRangeStatesScalar(first, fox, foy, centre_x + k, centre_y, n - k, bins + k, out + k);
  else
    return lanes | FirstRangeStatesScalar(first, fox, foy, centre_x + k, centre_y + k, n - k, bins + k, out + k);
}
}  // namespace
#include "visibility/lidar_trace_kernels.inc"
}  // namespace avx2
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif
#endif

bool TraceHasAvx2Code() {
#if defined(BEV_TRACE_HAS_AVX2)
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}

ObservationGrid TraceObservations(std::span<const SweepView> sweeps, const TraceOptions& options,
                                  TraceStats* stats) {
  BEV_CHECK(options.resolution_m > 0 && options.half_extent_m > 0 && options.ground_cell_m > 0 &&
            options.ground_radius_cells >= 0 && options.max_azimuth_fill_bins >= 0);
#if defined(BEV_TRACE_HAS_AVX2)
  // The ground trace's ray walk is scalar, and measured slower in the AVX2
  // region (BM_TraceObservations/1: 0.37 -> 0.49 ms): it keeps the baseline.
  if (options.code == TraceCode::kFastest && options.rule == VisibilityRule::kShadow &&
      TraceHasAvx2Code())
    return avx2::Trace(sweeps, options, stats);
#endif
  return baseline::Trace(sweeps, options, stats);
}

Mask ObservedMask(const ObservationGrid& grid, const GridSpec& spec,
                  const geom::Affine2& world_from_bev, CellPoint point) {
  BEV_CHECK(grid.observed.size() == static_cast<std::size_t>(grid.size) * grid.size);
#if defined(BEV_TRACE_HAS_AVX2)
  if (TraceHasAvx2Code()) return avx2::ReadObserved(grid, spec, world_from_bev, point);
#endif
  return ReadObserved(grid, spec, world_from_bev, point);
}

}  // namespace bev::visibility
