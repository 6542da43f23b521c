#include "visibility/lidar_trace.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <bit>
#include <cstring>
#include <limits>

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

// ObservedMask without its check. Compiled once, for the baseline, also
// when the AVX2 trace calls it: its walk is a chain of additions that AVX2
// does not shorten, and it measured slower in the AVX2 region
// (BM_ObservedMaskPerCamera 36 -> 40 us, measured before the walk
// interleaved rows).
Mask ReadObserved(const ObservationGrid& grid, const GridSpec& spec,
                  const geom::Affine2& world_from_bev, CellPoint point) {
  Mask mask(spec, 0);
  const std::uint8_t* observed = grid.observed.data();
  std::uint8_t* out = mask.data();
  ForEachSampledCell(grid, spec, world_from_bev, point,
                     [out, observed](std::size_t index, std::size_t cell) { out[index] = observed[cell]; });
  return mask;
}

}  // namespace

namespace baseline {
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
  return ReadObserved(grid, spec, world_from_bev, point);
}

}  // namespace bev::visibility
