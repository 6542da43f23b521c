#pragma once

#include <cmath>

namespace bev {

// numpy's np.round: round half to even (banker's rounding), which the reference
// scripts use for every vertex and ray index. std::nearbyint does the same
// under the default FE_TONEAREST mode, which we never change.
inline double RoundHalfEven(double v) { return std::nearbyint(v); }

}  // namespace bev
