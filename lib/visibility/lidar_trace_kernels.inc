// The LiDAR trace's code (TraceObservations), included by
// lidar_trace.cc once per instruction set it is compiled for, each time in its
// own namespace: no includes of its own, and nothing here may depend on which
// instruction set it is compiled for. Its includer provides, per namespace,
// the kernels written out per instruction set (FirstRangeStates, and for
// AVX2 its own ReadObserved), which give the same bits.

namespace {

// Every sweep's returns in the grid frame as three arrays, so that the
// per-return loops vectorise four (eight with AVX2) points at a time.
struct PointColumns {
  std::vector<float> x, y, z;
  std::size_t size() const { return x.size(); }
  void Resize(std::size_t n) {
    x.resize(n);
    y.resize(n);
    z.resize(n);
  }
};

// Lowest world z per coarse cell, then the minimum over the (2k+1)^2 block
// around each cell, so that a cell with no ground return (the shadow behind a
// car or a bus) still takes the ground of its neighbours.
class GroundHeight {
 public:
  // Cells of cell_m from (0, 0) to extent_m on both axes.
  GroundHeight(double extent_m, double cell_m, int radius)
      : inv_cell_(static_cast<float>(1.0 / cell_m)),
        radius_(radius),
        size_(std::max(1, static_cast<int>(std::ceil(extent_m / cell_m)))),
        lowest_(static_cast<std::size_t>(size_) * size_, kNone) {}

  // Lowers the cells under the points, writing each one's cell (for AtCell;
  // -1 outside the grid) to cells[k]. Consecutive returns mostly share a
  // cell: its minimum is carried in a register meanwhile, the same std::min
  // steps in the same order as one cell update per return.
  void AddAll(const PointColumns& points, int* cells) {
    const float* xs = points.x.data();
    const float* ys = points.y.data();
    const std::size_t n = points.size();
    for (std::size_t k = 0; k < n; ++k) cells[k] = Index(xs[k], ys[k]);  // vectorised
    const float* zs = points.z.data();
    int run_cell = -1;
    float run_min = kNone;
    for (std::size_t k = 0; k < n; ++k) {
      const int i = cells[k];
      if (i < 0) continue;
      if (i != run_cell) {
        if (run_cell >= 0) lowest_[run_cell] = run_min;
        run_cell = i;
        run_min = lowest_[i];
      }
      run_min = std::min(run_min, zs[k]);
    }
    if (run_cell >= 0) lowest_[run_cell] = run_min;
  }

  void Finish() {
    // The block minimum as a row pass then a column pass: min is exact and
    // (no NaN gets into lowest_: std::min keeps the old value) order-free.
    thread_local std::vector<float> rows;  // every entry written below
    rows.resize(lowest_.size());
    for (int r = 0; r < size_; ++r)
      for (int c = 0; c < size_; ++c) {
        float m = kNone;
        for (int cc = std::max(0, c - radius_); cc <= std::min(size_ - 1, c + radius_); ++cc)
          m = std::min(m, lowest_[r * size_ + cc]);
        rows[r * size_ + c] = m;
      }
    for (int r = 0; r < size_; ++r)
      for (int c = 0; c < size_; ++c) {
        float m = kNone;
        for (int rr = std::max(0, r - radius_); rr <= std::min(size_ - 1, r + radius_); ++rr)
          m = std::min(m, rows[rr * size_ + c]);
        lowest_[r * size_ + c] = m;
      }
  }

  // The ground under (x, y); +inf outside the grid (such returns are not traced).
  float At(float x, float y) const { return AtCell(Index(x, y)); }
  // The same for the cell AddAll wrote. Cell 0 is loaded for i < 0 and
  // dropped: a load without a branch, so that a loop over it vectorises (a
  // gather, under AVX2).
  float AtCell(int i) const {
    const float z = lowest_[static_cast<std::size_t>(std::max(i, 0))];
    return i >= 0 ? z : kNone;
  }
  // AtCell of cells[0, n) into out, the table's address held in a register
  // (through the member, the compiler reloads it after every store).
  void AtCells(const int* cells, std::size_t n, float* out) const {
    const float* lowest = lowest_.data();
    for (std::size_t k = 0; k < n; ++k) {
      const int i = cells[k];
      const float z = lowest[static_cast<std::size_t>(std::max(i, 0))];
      out[k] = i >= 0 ? z : kNone;
    }
  }

 private:
  static constexpr float kNone = std::numeric_limits<float>::infinity();
  // A multiply, not a divide: this runs twice per return. Selects, not
  // branches, so that AddAll's loop vectorises.
  int Index(float x, float y) const {
    const float c = x * inv_cell_;
    const float r = y * inv_cell_;
    const float size = static_cast<float>(size_);
    const bool inside = (r >= 0) & (r < size) & (c >= 0) & (c < size);  // false for NaN
    // Clamped first: the conversion must not see what `inside` rejects.
    const int ri = static_cast<int>(inside ? r : 0.0f), ci = static_cast<int>(inside ? c : 0.0f);
    return inside ? ri * size_ + ci : -1;
  }
  float inv_cell_;
  int radius_;
  int size_;
  std::vector<float> lowest_;
};

// Bins of the horizontal direction (dx, dy) at most `bin_rad` wide. The
// "diamond angle" (|dy| / (|dx| + |dy|) per quadrant) is monotonic in the true
// angle and needs no atan2; it is at most twice as coarse as the angle (at
// 45 degrees), hence 2 / bin_rad bins per quadrant.
class AzimuthBins {
 public:
  explicit AzimuthBins(double bin_rad)
      : per_quadrant_(std::max(1, static_cast<int>(std::ceil(2.0 / bin_rad)))) {}
  int count() const { return 4 * per_quadrant_; }
  int per_quadrant() const { return per_quadrant_; }
  int Of(float dx, float dy) const {
    const float ax = std::abs(dx), ay = std::abs(dy);
    const float sum = ax + ay;
    // Position within the quadrant, 0 on the quadrant's first axis.
    const bool odd = (dx >= 0) != (dy >= 0);
    const float t = sum > 0 ? (odd ? ax : ay) / sum : 0.0f;
    const int quadrant = dy >= 0 ? (dx >= 0 ? 0 : 1) : (dx < 0 ? 2 : 3);
    const int in_quadrant = std::min(per_quadrant_ - 1, static_cast<int>(t * per_quadrant_));
    return quadrant * per_quadrant_ + in_quadrant;
  }
  // Of for finite (dx, dy), without branches, for loops the compiler
  // vectorises: the zero-length guard as a floor on the sum, the position
  // clamped so that a rejected NaN lane converts safely.
  static int OfFinite(float dx, float dy, int per_quadrant, float per_quadrant_f) {
    const float ax = std::abs(dx), ay = std::abs(dy);
    const int right = dx >= 0, up = dy >= 0;
    const int odd = right ^ up;
    const int quadrant = 2 * (1 - up) + odd;
    const float t = std::min(1.0f, (odd ? ax : ay) / std::max(ax + ay, 1e-30f));
    return quadrant * per_quadrant + std::min(per_quadrant - 1, static_cast<int>(t * per_quadrant_f));
  }

 private:
  int per_quadrant_;
};

// The farthest traced return of an azimuth bin.
struct FarthestReturn {
  float distance2 = -1;  // squared, in cells; < 0: none yet
  std::uint32_t point = 0;  // into the world points
};

// The old rule: ground-band returns ray-traced, sweeps OR-ed.
void TraceGroundBand(std::span<const SweepView> sweeps, const TraceOptions& options,
                     const PointColumns& world, const GroundHeight& ground,
                     ObservationGrid* grid, TraceStats* stats) {
  const double inv_res = 1.0 / grid->resolution_m;
  std::uint8_t* observed = grid->observed.data();
  const int size = grid->size;
  const AzimuthBins bins(options.azimuth_bin_rad);
  thread_local std::vector<FarthestReturn> farthest;
  const float max_height = static_cast<float>(options.max_height_above_ground_m);
  constexpr float kNoGround = std::numeric_limits<float>::infinity();
  std::size_t k = 0;
  for (const SweepView& s : sweeps) {
    const Eigen::Vector3d origin = s.world_from_points * s.origin_in_points;
    const double ox = (origin.x() - grid->x_min_m) * inv_res;
    const double oy = (origin.y() - grid->y_min_m) * inv_res;
    farthest.assign(bins.count(), FarthestReturn{});
    const float fox = static_cast<float>(ox), foy = static_cast<float>(oy);
    const float inv_res_f = static_cast<float>(inv_res);
    for (std::size_t i = 0; i < s.points.size(); ++i, ++k) {
      const float wx = world.x[k], wy = world.y[k], wz = world.z[k];
      // Returns outside the grid have no ground estimate; their height is unknown.
      const float ground_z = ground.At(wx, wy);
      if (!(ground_z != kNoGround && wz - ground_z <= max_height)) continue;
      ++stats->num_traced;
      const float px = wx * inv_res_f;
      const float py = wy * inv_res_f;
      // The return's own cell; px, py >= 0 since it has a ground.
      const int col = std::min(static_cast<int>(px), size - 1);
      const int row = std::min(static_cast<int>(py), size - 1);
      observed[static_cast<std::size_t>(row) * size + col] = 1;
      const float dx = px - fox;
      const float dy = py - foy;
      FarthestReturn& f = farthest[bins.Of(dx, dy)];
      const float d2 = dx * dx + dy * dy;
      if (d2 > f.distance2) f = {d2, static_cast<std::uint32_t>(k)};
    }
    for (const FarthestReturn& f : farthest) {
      if (f.distance2 < 0) continue;
      ++stats->num_rays;
      const double end_x = world.x[f.point], end_y = world.y[f.point];
      TraceRay(ox, oy, end_x * inv_res, end_y * inv_res, size, [observed, size](int row, int col) {
        observed[static_cast<std::size_t>(row) * size + col] = 1;
      });
    }
  }
}

// A return as the shadow rule sorts it within its bin: horizontal range from
// the sweep's origin (> 0) in the high word and, for an obstacle, where its
// shadow ends (cells, >= range) in the low word, 0 for a ground return. Both
// are positive floats, whose bits order as they do, so one integer compare
// orders by range, ground first on ties, then by shadow end.
using BinnedReturn = std::uint64_t;
inline BinnedReturn MakeBinnedReturn(float range, float shadow_end) {
  const std::uint64_t low = shadow_end < 0 ? 0 : std::bit_cast<std::uint32_t>(shadow_end);
  return std::uint64_t{std::bit_cast<std::uint32_t>(range)} << 32 | low;
}
inline float RangeOf(BinnedReturn r) { return std::bit_cast<float>(static_cast<std::uint32_t>(r >> 32)); }
inline bool IsGround(BinnedReturn r) { return static_cast<std::uint32_t>(r) == 0; }
inline float ShadowEndOf(BinnedReturn r) { return std::bit_cast<float>(static_cast<std::uint32_t>(r)); }

// Shadowed range intervals of one sweep, per azimuth bin (squared cells).
struct ShadowInterval {
  float start2 = 0;
  float end2 = 0;
};

// w sorted by start, for w.size() <= N: each interval goes to its rank
// among the starts (ties by position). The ranks of kRankLanes intervals at
// a time (the includer's: a register of floats, as GCC vector types), each
// step comparing all of them with one start: a fixed count of compares and
// no branch that depends on the data. Real sweeps (trees, poles) put up
// to two dozen intervals in a window (median 8), whose insertion sort
// mispredicted at every step.
template <std::size_t N>
void RankSort(std::span<ShadowInterval> w) {
  constexpr std::size_t kLanes = kRankLanes;
  static_assert(N % kLanes == 0);
  using Floats = float __attribute__((vector_size(4 * kLanes)));
  using Ints = std::int32_t __attribute__((vector_size(4 * kLanes)));
  const std::size_t n = w.size();
  alignas(4 * kLanes) float starts[N];  // padded with +inf: those lanes' ranks are not used
  std::fill_n(starts, N, std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < n; ++i) starts[i] = w[i].start2;
  Ints lane;
  for (std::size_t l = 0; l < kLanes; ++l) lane[l] = static_cast<std::int32_t>(l);
  alignas(4 * kLanes) std::int32_t rank[N];
  for (std::size_t first = 0; first < n; first += kLanes) {
    Floats mine;
    std::memcpy(&mine, starts + first, sizeof mine);
    const Ints index = lane + static_cast<std::int32_t>(first);
    // Counted: the starts below the lane's, and the equal ones before it.
    // Outside the block's own lanes every j is before all of them or after.
    const std::size_t block_end = std::min(n, first + kLanes);
    Ints count = {};  // -1 per start counted
    for (std::size_t j = 0; j < first; ++j) count += (Floats{} + starts[j]) <= mine;
    for (std::size_t j = first; j < block_end; ++j) {
      const Floats other = Floats{} + starts[j];
      const Ints before = index > static_cast<std::int32_t>(j);
      count += (other < mine) | ((other == mine) & before);
    }
    for (std::size_t j = block_end; j < n; ++j) count += (Floats{} + starts[j]) < mine;
    const Ints ranks = -count;
    std::memcpy(rank + first, &ranks, sizeof ranks);
  }
  float start_of[N], end_of[N];  // by rank; [0, n) written below
  for (std::size_t i = 0; i < n; ++i) {
    start_of[rank[i]] = w[i].start2;
    end_of[rank[i]] = w[i].end2;
  }
  for (std::size_t r = 0; r < n; ++r) w[r] = {start_of[r], end_of[r]};
}

// Sorts w by start and replaces it, in place, by the union as disjoint
// intervals, touching ones joined; returns their count. The union is the
// same whatever the order of equal starts.
std::size_t UniteIntervals(std::span<ShadowInterval> w) {
  if (w.empty()) return 0;
  // A handful (insertion is cheaper), or more than the rank sort's slots.
  if (w.size() <= 4 || w.size() > 32) {
    for (std::size_t p = 1; p < w.size(); ++p)
      for (std::size_t q = p; q > 0 && w[q].start2 < w[q - 1].start2; --q) std::swap(w[q], w[q - 1]);
  } else {
    RankSort<32>(w);
  }
  std::size_t merged = 0;
  for (std::size_t q = 1; q < w.size(); ++q) {
    if (w[q].start2 <= w[merged].end2)
      w[merged].end2 = std::max(w[merged].end2, w[q].end2);
    else
      w[++merged] = w[q];
  }
  return merged + 1;
}

// Added to a state by the keyframe's cell loop: the bin has more hidden
// ranges than its first, still to be tested.

// A bin's hidden ranges: disjoint, by start, the first inline (most bins
// have at most one; none: start2 = end2 = 0), the rest at [more_begin,
// more_end) of an interval array. known: the bin has returns near enough,
// so a cell outside every range is seen (else undecided).
struct Profile {
  float start2 = 0;
  float end2 = 0;
  int more_begin = 0;
  int more_end = 0;
  bool known = false;
};

class SweepShadows {
 public:
  // Bins the returns world[first, first + count) of one sweep, origin (ox, oy)
  // in cells and oz in metres.
  // ground_cells[i]: world[i]'s ground cell (GroundHeight::AddAll).
  void Build(const PointColumns& world, const std::vector<int>& ground_cells,
             std::size_t first, std::size_t count, const GroundHeight& ground,
             const AzimuthBins& bins, double ox, double oy, double oz, const TraceOptions& options,
             double resolution_m, TraceStats* stats) {
    const int num_bins = bins.count();
    const float inv_res = static_cast<float>(1.0 / resolution_m);
    const float res = static_cast<float>(resolution_m);
    const float fox = static_cast<float>(ox), foy = static_cast<float>(oy);
    const float foz = static_cast<float>(oz);
    const float min_height = static_cast<float>(options.obstacle_min_height_m);
    const float tan_margin = static_cast<float>(std::tan(options.obstacle_top_margin_rad));
    constexpr float kInf = std::numeric_limits<float>::infinity();
    bin_of_.resize(count);
    range_.resize(count);
    shadow_end_.resize(count);
    ground_z_.resize(count);
    ground.AtCells(ground_cells.data() + first, count, ground_z_.data());
    // Two loops without branches, so that the compiler vectorises them (few
    // arrays each: the run-time alias checks of more would stop it).
    // Each return's range and shadow end; for an obstacle, the sight
    // line over the top (the return's elevation plus the margin) meets the
    // ground at H (1 + u t) / (u - t): u = tan of the return's depression,
    // t = tan(margin), H = sensor above the ground.
    const float* xs = world.x.data() + first;
    const float* ys = world.y.data() + first;
    const float* zs = world.z.data() + first;
    const float* ground_z = ground_z_.data();
    float* ranges = range_.data();
    float* shadow_ends = shadow_end_.data();
    for (std::size_t i = 0; i < count; ++i) {
      const float wz = zs[i], gz = ground_z[i];
      const float dx = xs[i] * inv_res - fox;
      const float dy = ys[i] * inv_res - foy;
      const float range = std::sqrt(dx * dx + dy * dy);
      const float sensor_height = foz - gz;
      const float u = (foz - wz) / (range * res);
      const float reach =
          std::max(range, sensor_height * (1 + u * tan_margin) / (u - tan_margin) * inv_res);
      const float obstacle_end = sensor_height > 0 ? (u > tan_margin ? reach : kInf) : kInf;
      ranges[i] = range;
      shadow_ends[i] = wz - gz > min_height ? obstacle_end : -1.0f;
    }
    // Each return's bin (AzimuthBins::Of), -1 for one outside the grid (no
    // ground), off the ego vehicle or straight above or below the sensor
    // (ax + ay > 0 for the rest).
    const int per_quadrant = bins.per_quadrant();
    const float per_quadrant_f = static_cast<float>(per_quadrant);
    const float nearest = std::max(1e-3f, static_cast<float>(options.ego_return_radius_m / resolution_m));
    int* bin_of = bin_of_.data();
    for (std::size_t i = 0; i < count; ++i) {
      const float dx = xs[i] * inv_res - fox, dy = ys[i] * inv_res - foy;  // as above
      const bool kept = (ground_z[i] != kInf) & (ranges[i] > nearest);
      const int b = AzimuthBins::OfFinite(dx, dy, per_quadrant, per_quadrant_f);
      bin_of[i] = kept ? b : -1;
    }
    // Each bin's returns, two ways that give every bin the same keys. A
    // synthetic column's returns are consecutive and share a bin: most bins
    // are one run of consecutive returns, sorted where they lie, and the runs
    // of the rest are chained from first_run_ and gathered. A real sweep
    // spreads a firing over several bins (1.3 returns a run): there a
    // counting sort by bin puts each bin's returns side by side (the chains
    // and gathers were a third of this function). The bins' changes among
    // the first returns tell which.
    const std::size_t probe = std::min<std::size_t>(count, 2048);
    std::size_t changes = 0;
    for (std::size_t i = 1; i < probe; ++i) changes += bin_of[i] != bin_of[i - 1];
    const bool by_counting = 4 * changes > probe;  // runs shorter than four returns
    int num_in_grid = 0, num_obstacles = 0;  // locals: stats may alias the arrays
    BinnedReturn* keys = nullptr;
    Run* runs = nullptr;
    int* first_run = nullptr;
    int* bin_start = nullptr;  // by_counting: bin b's keys at [bin_start[b], bin_start[b + 1])
    std::uint8_t* has_obstacle = nullptr;
    filled_.clear();
    if (by_counting) {
      bin_start_.assign(static_cast<std::size_t>(num_bins) + 2, 0);
      bin_start = bin_start_.data();
      for (std::size_t i = 0; i < count; ++i) {
        const int b = bin_of[i];
        ++bin_start[(b < 0 ? num_bins : b) + 1];  // bin num_bins: the returns of none
      }
      for (int b = 0; b < num_bins; ++b) bin_start[b + 1] += bin_start[b];
      num_in_grid = bin_start[num_bins];
      keys_.resize(static_cast<std::size_t>(num_in_grid));
      keys = keys_.data();
      bin_next_.assign(bin_start, bin_start + num_bins);
      has_obstacle_.assign(num_bins, 0);
      int* next = bin_next_.data();
      has_obstacle = has_obstacle_.data();
      for (std::size_t i = 0; i < count; ++i) {
        const int b = bin_of[i];
        if (b < 0) continue;
        const bool obstacle = shadow_ends[i] >= 0;
        keys[next[b]++] = MakeBinnedReturn(ranges[i], shadow_ends[i]);
        has_obstacle[b] |= obstacle;
        num_obstacles += obstacle;
      }
      for (int b = 0; b < num_bins; ++b)
        if (bin_start[b] < bin_start[b + 1]) filled_.push_back(b);
    } else {
      keys_.resize(count);
      keys = keys_.data();
      for (std::size_t i = 0; i < count; ++i) keys[i] = MakeBinnedReturn(ranges[i], shadow_ends[i]);
      if (runs_.size() < count) runs_.resize(count);  // at most one per return
      runs = runs_.data();
      first_run_.assign(num_bins, -1);
      first_run = first_run_.data();
      int num_runs = 0;
      for (std::size_t i = 0; i < count;) {
        const int b = bin_of[i];
        if (b < 0) {
          ++i;
          continue;
        }
        std::size_t end = i;
        int obstacles = 0;
        for (; end < count && bin_of[end] == b; ++end) obstacles += shadow_ends[end] >= 0;
        runs[num_runs] = {static_cast<int>(i), static_cast<int>(end), first_run[b], obstacles > 0};
        first_run[b] = num_runs++;
        num_in_grid += static_cast<int>(end - i);
        num_obstacles += obstacles;
        i = end;
      }
      for (int b = 0; b < num_bins; ++b)
        if (first_run[b] >= 0) filled_.push_back(b);
    }
    stats->num_traced += num_in_grid;
    stats->num_rays += num_obstacles;

    // Per bin: sort by range (ground first on ties), then sweep outwards.
    const float clip_gap = static_cast<float>(options.shadow_clip_gap_m) * inv_res;
    // first_interval_[b]: where bin b's intervals start; set up to `done`.
    first_interval_.resize(num_bins + 1);
    first_interval_[0] = 0;
    intervals_.clear();
    auto emit = [this](float start, float end) {
      if (end > start) intervals_.push_back({start * start, end * end});
    };
    int done = 0;
    for (const int b : filled_) {
      std::fill(first_interval_.begin() + done + 1, first_interval_.begin() + b + 1,
                static_cast<int>(intervals_.size()));  // the bins between: none
      done = b + 1;
      first_interval_[b + 1] = static_cast<int>(intervals_.size());
      // Ground returns alone cast no shadow.
      BinnedReturn* begin;
      BinnedReturn* end;
      if (by_counting) {
        if (!has_obstacle[b]) continue;
        begin = keys + bin_start[b];
        end = keys + bin_start[b + 1];
      } else {
        bool any_obstacle = false;
        for (int r = first_run[b]; r >= 0; r = runs[r].next) any_obstacle |= runs[r].obstacle;
        if (!any_obstacle) continue;
        const Run& run = runs[first_run[b]];
        begin = keys + run.begin;
        end = keys + run.end;
        if (run.next >= 0) {
          gathered_.clear();
          for (int r = first_run[b]; r >= 0; r = runs[r].next)
            gathered_.insert(gathered_.end(), keys + runs[r].begin, keys + runs[r].end);
          begin = gathered_.data();
          end = begin + gathered_.size();
        }
      }
      // Keys are whole integers, so any sort orders them alike. A nuScenes
      // bin holds a few dozen returns (insertion sort); an Argoverse column of
      // two 32-beam lidars can hold hundreds.
      if (end - begin > 48) {
        std::sort(begin, end);
      } else {
        for (BinnedReturn* p = begin + 1; p < end; ++p) {
          const BinnedReturn r = *p;
          BinnedReturn* q = p;
          for (; q > begin && r < q[-1]; --q) *q = q[-1];
          *q = r;
        }
      }
      bool active = false;
      float start = 0, stop = 0;
      for (const BinnedReturn* p = begin; p < end; ++p) {
        const float range = RangeOf(*p);
        if (IsGround(*p)) {
          // A ground return well beyond the obstacle: the beam passed over it.
          if (active && range >= start + clip_gap) {
            emit(start, std::min(stop, range));
            active = false;
          }
        } else if (active && range <= stop) {
          stop = std::max(stop, ShadowEndOf(*p));
        } else {
          if (active) emit(start, stop);
          active = true;
          start = range;
          stop = ShadowEndOf(*p);
        }
      }
      if (active) emit(start, stop);
      first_interval_[b + 1] = static_cast<int>(intervals_.size());
    }
    std::fill(first_interval_.begin() + done + 1, first_interval_.end(),
              static_cast<int>(intervals_.size()));

    profiles_.assign(num_bins, Profile{});
    ResolveOwnProfiles(options.shadow_spread_bins, options.window_union);
    BorrowProfiles(options.max_azimuth_fill_bins);
  }


  // Bin `b`: -1 = no returns near enough (unknown), 0 = seen, 1 = in a shadow.
  int Classify(int b, float range2) const {
    const Profile& p = profiles_[b];
    if (!p.known) return -1;
    if (range2 >= p.start2 && range2 < p.end2) return 1;
    for (int i = p.more_begin; i < p.more_end; ++i)
      if (range2 >= intervals_[i].start2 && range2 < intervals_[i].end2) return 1;
    return 0;
  }

  // Raw arrays for the cell loop: its uint8 stores may alias anything, so
  // members would be reloaded per cell.
  const Profile* profiles() const { return profiles_.data(); }
  const ShadowInterval* intervals() const { return intervals_.data(); }
  std::size_t num_intervals() const { return intervals_.size(); }

 private:
  // Bin b's profile: the intervals [first, last) of `all`.
  void SetProfile(int b, const std::vector<ShadowInterval>& all, int first, int last) {
    Profile& p = profiles_[b];
    if (first < last) p.start2 = all[first].start2, p.end2 = all[first].end2;
    p.more_begin = std::min(first + 1, last);
    p.more_end = last;
    p.known = true;
  }

  // The profile of each bin with returns: its shadows and those of the bins
  // within `reach` on either side, merged: one firing's returns need not
  // share a bin (see TraceOptions::shadow_spread_bins), so a bin holding only
  // the lower beams' returns of a column must not call "seen" what its upper
  // beams hid.
  void ResolveOwnProfiles(int reach, WindowUnion how) {
    const int num_bins = static_cast<int>(profiles_.size());
    reach = std::min(reach, num_bins / 2);  // one wrap at most (coarse bins)
    if (reach <= 0 || intervals_.empty()) {
      for (const int b : filled_) SetProfile(b, intervals_, first_interval_[b], first_interval_[b + 1]);
      return;
    }
    spread_.clear();
    if (how == WindowUnion::kByData) {
      // Where most windows hold many intervals (a real sweep's a dozen; a
      // synthetic sweep's none to three, whose insertion sorts cost less),
      // every window is united at once, in start order.
      std::size_t several = 0, in_several = 0;  // windows of two or more; their intervals
      for (const int b : filled_) {
        if (b < reach || b + reach >= num_bins) continue;
        const int count = first_interval_[b + reach + 1] - first_interval_[b - reach];
        several += count > 1;
        in_several += count > 1 ? count : 0;
      }
      const bool many = 4 * several >= filled_.size() && in_several >= 5 * several;
      how = many ? WindowUnion::kInStartOrder : WindowUnion::kEachWindow;
    }
    if (how == WindowUnion::kInStartOrder) {
      UniteWindowsInStartOrder(reach);
      intervals_.swap(spread_);
      return;
    }
    for (const int b : filled_) {
      const int first = static_cast<int>(spread_.size());
      // Away from the wrap the window's intervals are one run of intervals_:
      // none or one (most bins) need no sorting.
      if (b >= reach && b + reach < num_bins) {
        const int lo = first_interval_[b - reach], hi = first_interval_[b + reach + 1];
        if (hi - lo <= 1) {
          if (hi > lo) spread_.push_back(intervals_[lo]);
          SetProfile(b, spread_, first, static_cast<int>(spread_.size()));
          continue;
        }
        window_.assign(intervals_.begin() + lo, intervals_.begin() + hi);
      } else {
        window_.clear();
        for (int d = -reach; d <= reach; ++d) {
          int n = b + d;
          if (n < 0) n += num_bins;
          if (n >= num_bins) n -= num_bins;
          for (int i = first_interval_[n]; i < first_interval_[n + 1]; ++i)
            window_.push_back(intervals_[i]);
        }
      }
      const std::size_t n = UniteIntervals(window_);
      spread_.insert(spread_.end(), window_.begin(), window_.begin() + n);
      SetProfile(b, spread_, first, static_cast<int>(spread_.size()));
    }
    intervals_.swap(spread_);
  }

  // Every window's union at once (ResolveOwnProfiles' windows, the same
  // sets): the sweep's intervals sorted by start, each joins or ends the
  // running union of each window holding it, as UniteIntervals' merge does
  // window by window. No window is sorted (their sort and merge were a
  // fifth of a real-sweep label): one radix sort of the sweep's starts, and
  // a few operations per interval and window without a branch on the data.
  // An ended union interval is appended to one list (window, interval),
  // then grouped by window. Appends spread_ and sets the filled bins'
  // profiles.
  [[gnu::noinline]] void UniteWindowsInStartOrder(int reach) {
    const int num_bins = static_cast<int>(profiles_.size());
    const std::size_t n = intervals_.size();
    // Sort keys: a start's bits (positive floats order as their bits) over
    // the interval's index; three 11-bit digits, least significant first.
    constexpr int kDigitBits = 11, kDigits = 3;
    constexpr std::uint32_t kDigitMask = (1u << kDigitBits) - 1;
    sort_keys_.resize(n);
    sort_scratch_.resize(n);
    interval_bin_.resize(n);
    std::array<std::array<std::uint32_t, kDigitMask + 1>, kDigits> counts{};
    for (int b = 0; b < num_bins; ++b) {
      for (int i = first_interval_[b]; i < first_interval_[b + 1]; ++i) {
        const std::uint32_t bits = std::bit_cast<std::uint32_t>(intervals_[i].start2);
        sort_keys_[i] = std::uint64_t{bits} << 32 | static_cast<std::uint32_t>(i);
        interval_bin_[i] = b;
        for (int d = 0; d < kDigits; ++d) ++counts[d][(bits >> (kDigitBits * d)) & kDigitMask];
      }
    }
    std::uint64_t* from = sort_keys_.data();
    std::uint64_t* to = sort_scratch_.data();
    for (int d = 0; d < kDigits; ++d) {
      std::uint32_t total = 0;
      for (std::uint32_t& c : counts[d]) total += std::exchange(c, total);
      const int shift = 32 + kDigitBits * d;
      for (std::size_t i = 0; i < n; ++i) to[counts[d][(from[i] >> shift) & kDigitMask]++] = from[i];
      std::swap(from, to);
    }
    // The running union interval of each window (start -inf: none yet).
    constexpr float kNone = -std::numeric_limits<float>::infinity();
    union_start_.assign(num_bins, kNone);
    union_end_.assign(num_bins, kNone);
    const std::size_t max_ended = n * static_cast<std::size_t>(2 * reach + 1) + 1;
    if (ended_capacity_ < max_ended) {
      ended_.reset(new EndedInterval[max_ended]);  // uninitialised: written before read
      ended_capacity_ = max_ended;
    }
    EndedInterval* ended = ended_.get();
    float* union_start = union_start_.data();
    float* union_end = union_end_.data();
    std::size_t num_ended = 0;
    auto add = [&](int window, ShadowInterval interval) {
      const float start = union_start[window], end = union_end[window];
      const bool join = interval.start2 <= end;
      ended[num_ended] = {window, start, end};  // kept when the interval ends it
      num_ended += !join & (start != kNone);
      union_start[window] = join ? start : interval.start2;
      union_end[window] = join ? std::max(end, interval.end2) : interval.end2;
    };
    // The default reach, 4, where registers hold eight floats: nine windows
    // side by side, eight of them in one step (GCC vector types) and the
    // ninth alone. The lanes' arithmetic is add's; the ended intervals are
    // appended lane by lane.
    using Floats = float __attribute__((vector_size(32)));
    using Ints = std::int32_t __attribute__((vector_size(32)));
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = static_cast<std::uint32_t>(from[k]);
      const ShadowInterval interval = intervals_[i];
      const int b = interval_bin_[i];
      if (kEightFloatLanes && reach == 4 && b >= reach && b + reach < num_bins) {
        const int first = b - reach;
        Floats start, end;
        std::memcpy(&start, union_start + first, sizeof start);
        std::memcpy(&end, union_end + first, sizeof end);
        const Floats interval_start = Floats{} + interval.start2, interval_end = Floats{} + interval.end2;
        const Ints join = interval_start <= end;
        const Ints ends = ~join & (start != kNone);
        const Floats new_start = join ? start : interval_start;
        const Floats new_end = join ? (end < interval_end ? interval_end : end) : interval_end;
        std::memcpy(union_start + first, &new_start, sizeof new_start);
        std::memcpy(union_end + first, &new_end, sizeof new_end);
        std::int32_t lanes[8];
        std::memcpy(lanes, &ends, sizeof lanes);
        for (unsigned bits = LaneBits(lanes); bits != 0; bits &= bits - 1) {
          const int l = std::countr_zero(bits);
          ended[num_ended++] = {first + l, start[l], end[l]};
        }
        add(b + reach, interval);
      } else if (b >= reach && b + reach < num_bins) {
        for (int w = b - reach; w <= b + reach; ++w) add(w, interval);
      } else {
        for (int d = -reach; d <= reach; ++d) {
          int w = b + d;
          if (w < 0) w += num_bins;
          if (w >= num_bins) w -= num_bins;
          add(w, interval);
        }
      }
    }
    // Grouped by window, in order of start within each (a stable counting
    // sort); each window's last union interval is still running.
    ended_start_.assign(static_cast<std::size_t>(num_bins) + 1, 0);
    for (std::size_t e = 0; e < num_ended; ++e) ++ended_start_[ended[e].window + 1];
    for (int b = 0; b < num_bins; ++b) ended_start_[b + 1] += ended_start_[b];
    ended_by_window_.resize(num_ended);
    ended_next_.assign(ended_start_.begin(), ended_start_.end() - 1);
    for (std::size_t e = 0; e < num_ended; ++e)
      ended_by_window_[ended_next_[ended[e].window]++] = {ended[e].start2, ended[e].end2};
    for (const int b : filled_) {
      const int first = static_cast<int>(spread_.size());
      spread_.insert(spread_.end(), ended_by_window_.begin() + ended_start_[b],
                     ended_by_window_.begin() + ended_start_[b + 1]);
      if (union_start[b] != kNone) spread_.push_back({union_start[b], union_end[b]});
      SetProfile(b, spread_, first, static_cast<int>(spread_.size()));
    }
  }

  // Bins without returns borrow the profile of the nearest bin with returns
  // (circularly; on a tie the lower index) at most `reach` bins away, and
  // stay unknown farther: gap by gap between consecutive bins with returns.
  void BorrowProfiles(int reach) {
    const int num_bins = static_cast<int>(profiles_.size());
    for (std::size_t i = 0; i < filled_.size(); ++i) {
      const int a = filled_[i];
      // The next bin with returns, unwrapped (itself, a turn on, when alone).
      const int next = i + 1 < filled_.size() ? filled_[i + 1] : filled_[0] + num_bins;
      const int b = next >= num_bins ? next - num_bins : next;
      const int gap = next - a - 1;
      const bool a_wins_ties = a < b;
      for (int k = 1; k <= gap; ++k) {
        const int from_a = k, from_b = gap + 1 - k;
        if (from_a > reach && from_b > reach) {
          k = gap - reach;  // on to the first bin within reach of b
          continue;
        }
        const int source = from_a < from_b || (from_a == from_b && a_wins_ties) ? a : b;
        const int bin = a + k < num_bins ? a + k : a + k - num_bins;
        profiles_[bin] = profiles_[source];
      }
    }
  }

  std::vector<float> ground_z_;  // per return
  std::vector<int> bin_of_;
  std::vector<float> range_, shadow_end_;  // per return
  std::vector<BinnedReturn> keys_, gathered_;  // per return (by bin when counted); a bin of several runs
  std::vector<int> bin_start_, bin_next_;  // the counting sort's
  std::vector<std::uint8_t> has_obstacle_;  // per bin, the counting sort's
  // Returns [begin, end) of one bin; the bin's next run (-1: none);
  // whether one of them is an obstacle.
  struct Run {
    int begin, end, next;
    bool obstacle;
  };
  std::vector<Run> runs_;
  std::vector<int> first_run_;  // per bin, -1: no returns
  std::vector<int> filled_;  // the bins with returns, ascending
  std::vector<int> first_interval_;
  std::vector<ShadowInterval> intervals_;
  std::vector<ShadowInterval> spread_, window_;
  // UniteWindowsInStartOrder's.
  struct EndedInterval {
    int window;
    float start2, end2;
  };
  std::vector<std::uint64_t> sort_keys_, sort_scratch_;
  std::vector<int> interval_bin_;
  std::vector<float> union_start_, union_end_;  // per window
  std::unique_ptr<EndedInterval[]> ended_;
  std::size_t ended_capacity_ = 0;
  std::vector<int> ended_start_, ended_next_;  // per window
  std::vector<ShadowInterval> ended_by_window_;
  std::vector<Profile> profiles_;
};

// Andrew's monotone chain of a box's four corners into hull[0, k), k
// returned; counter-clockwise, no collinear points. Fixed arrays: no
// allocation per box.
int ConvexHull(std::array<Eigen::Vector2d, 4> points, std::array<Eigen::Vector2d, 8>* out) {
  std::sort(points.begin(), points.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y();
  });
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::array<Eigen::Vector2d, 8>& hull = *out;
  std::size_t k = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  for (std::size_t i = points.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  return static_cast<int>(k > 1 ? k - 1 : k);
}

// The direction (dx, dy) at the centre of azimuth bin `b`: the inverse of
// AzimuthBins::Of's diamond angle.
Eigen::Vector2d BinDirection(int b, int per_quadrant) {
  const int quadrant = b / per_quadrant;
  const double t = (b % per_quadrant + 0.5) / per_quadrant;
  // Quadrants 0 and 2 measure ay / (ax + ay), 1 and 3 ax / (ax + ay).
  const double ax = quadrant % 2 == 0 ? 1 - t : t, ay = quadrant % 2 == 0 ? t : 1 - t;
  return {quadrant == 0 || quadrant == 3 ? ax : -ax, quadrant <= 1 ? ay : -ay};
}

// The keyframe's annotated boxes as shadowed range intervals per azimuth bin
// (squared cells), exact along each bin's centre ray: a ray through the
// footprint from t_in to t_out hides the ground from t_in to where the sight
// line over the top face's farthest point t_out meets the box's bottom plane,
// t_out H / (H - h) (endless when the top is at or above the sensor).
class BoxShadows {
 public:
  // Calls add(bin, interval) for each box and bin its shadow crosses.
  template <typename Add>
  void Build(std::span<const ObstacleBox> boxes, const ObservationGrid& grid,
             const AzimuthBins& bins, double ox, double oy, double oz, Add&& add) {
    const int num_bins = bins.count();
    if (boxes.empty()) return;
    if (directions_per_quadrant_ != bins.per_quadrant()) {
      // The unit centre direction of every bin, once per bin width.
      directions_per_quadrant_ = bins.per_quadrant();
      directions_.resize(num_bins);
      for (int b = 0; b < num_bins; ++b)
        directions_[b] = BinDirection(b, directions_per_quadrant_).normalized();
    }
    const double inv_res = 1.0 / grid.resolution_m;
    for (const ObstacleBox& box : boxes) {
      std::array<Eigen::Vector2d, 4> corners;
      for (std::size_t i = 0; i < corners.size(); ++i) {
        const Eigen::Vector2d& p = box.footprint_world[i];
        corners[i] = {(p.x() - grid.x_min_m) * inv_res - ox, (p.y() - grid.y_min_m) * inv_res - oy};
      }
      std::array<Eigen::Vector2d, 8> hull_points;
      const std::span<const Eigen::Vector2d> hull(
          hull_points.data(), static_cast<std::size_t>(ConvexHull(corners, &hull_points)));  // counter-clockwise
      if (hull.size() < 3) continue;
      // A box holding the sensor (the ego's own) would hide everything.
      bool inside = true;
      for (std::size_t i = 0; i < hull.size() && inside; ++i) {
        const Eigen::Vector2d e = hull[(i + 1) % hull.size()] - hull[i];
        inside = e.x() * -hull[i].y() - e.y() * -hull[i].x() > 0;
      }
      const double sensor_above = oz - box.bottom_z_m;
      const double height = box.top_z_m - box.bottom_z_m;
      if (inside || sensor_above <= 0 || !(height > 0)) continue;
      const double factor = height < sensor_above ? sensor_above / (sensor_above - height)
                                                  : std::numeric_limits<double>::infinity();
      // The bins the footprint spans: under pi from outside, so the shortest
      // circular range holding every corner's bin.
      const int b0 = bins.Of(static_cast<float>(hull[0].x()), static_cast<float>(hull[0].y()));
      int lo = 0, hi = 0;
      for (const Eigen::Vector2d& c : hull) {
        const int b = bins.Of(static_cast<float>(c.x()), static_cast<float>(c.y()));
        const int delta = ((b - b0) % num_bins + num_bins + num_bins / 2) % num_bins - num_bins / 2;
        lo = std::min(lo, delta);
        hi = std::max(hi, delta);
      }
      // The hull's edges e from a, and num = cross(e, -a): per box, not per bin.
      edges_.clear();
      for (std::size_t i = 0; i < hull.size(); ++i) {
        const Eigen::Vector2d a = hull[i], e = hull[(i + 1) % hull.size()] - a;
        edges_.push_back({e, e.x() * -a.y() - e.y() * -a.x()});
      }
      for (int d = lo; d <= hi; ++d) {
        // b0 + d mod num_bins: |d| <= num_bins / 2, so one wrap at most.
        int b = b0 + d;
        if (b < 0) b += num_bins;
        if (b >= num_bins) b -= num_bins;
        const Eigen::Vector2d& dir = directions_[b];
        // Cyrus-Beck: the ray t * dir against the hull's inner half-planes.
        double t_in = 0, t_out = std::numeric_limits<double>::infinity();
        for (const Edge& edge : edges_) {
          const Eigen::Vector2d& e = edge.e;
          // Inside: cross(e, p - a) >= 0; along the ray: num + t * den.
          const double num = edge.num;
          const double den = e.x() * dir.y() - e.y() * dir.x();
          if (den == 0) {
            if (num < 0) t_out = -1;
          } else if (den > 0) {
            t_in = std::max(t_in, -num / den);
          } else {
            t_out = std::min(t_out, -num / den);
          }
        }
        if (!(t_in < t_out)) continue;
        const double end = t_out * factor;
        add(b, ShadowInterval{static_cast<float>(t_in * t_in),
                              static_cast<float>(std::isinf(end) ? end : end * end)});
      }
    }
  }

 private:
  struct Edge {
    Eigen::Vector2d e;
    double num;
  };
  std::vector<Edge> edges_;
  std::vector<Eigen::Vector2d> directions_;  // by bin
  int directions_per_quadrant_ = 0;          // the bins of directions_
};

// The cells the shadow rule classifies when sampled_grids ask for few: one
// entry per cell a sampled grid reads, in the grids' walk order (a cell read
// twice is classified twice, the same way), with its centre in grid cells.
struct CellList {
  std::vector<std::uint32_t> mask_index;  // into its sampled grid's mask
  std::vector<float> centre_x;            // col + 0.5
  std::vector<float> centre_y;            // row + 0.5
  std::vector<std::size_t> grid_first;  // sampled grid g: entries [grid_first[g], grid_first[g + 1])
  std::size_t size() const { return mask_index.size(); }
};

// The keyframe's hidden ranges per azimuth bin (Profile, the rest in
// intervals()): its returns' shadows and its boxes' shadows in one union, so
// that a cell tests one list.
class KeyframeProfiles {
 public:
  // The returns' shadows (SweepShadows' profiles); then Add the boxes', then
  // Finish.
  void Start(const SweepShadows& shadows, int num_bins) {
    profiles_.assign(shadows.profiles(), shadows.profiles() + num_bins);
    more_.assign(shadows.intervals(), shadows.intervals() + shadows.num_intervals());
    spilled_.clear();
  }
  // Most boxes' shadows along a bin overlap or touch its only interval
  // (their shadows are long): then the union of the two is their hull, kept
  // inline. The rest wait for Finish.
  void Add(int b, const ShadowInterval& interval) {
    Profile& p = profiles_[b];
    if (p.more_begin < p.more_end) {
      spilled_.push_back({b, interval});
    } else if (!(p.start2 < p.end2)) {
      p.start2 = interval.start2, p.end2 = interval.end2;
    } else if (interval.start2 <= p.end2 && p.start2 <= interval.end2) {
      p.start2 = std::min(p.start2, interval.start2);
      p.end2 = std::max(p.end2, interval.end2);
    } else {
      spilled_.push_back({b, interval});
    }
  }
  // The bins with waiting intervals: their union with the bin's own.
  void Finish() {
    // The spills grouped by bin, ascending: a counting sort (the bins are
    // dense; a real sweep under a street's boxes spills thousands, whose
    // std::sort was 5 % of a label). The order within a bin does not matter
    // to the union.
    const std::size_t num_bins = profiles_.size();
    spill_start_.assign(num_bins + 1, 0);
    for (const Spilled& s : spilled_) ++spill_start_[static_cast<std::size_t>(s.bin) + 1];
    for (std::size_t b = 0; b < num_bins; ++b) spill_start_[b + 1] += spill_start_[b];
    by_bin_.resize(spilled_.size());
    spill_next_.assign(spill_start_.begin(), spill_start_.end() - 1);
    for (const Spilled& s : spilled_) by_bin_[spill_next_[static_cast<std::size_t>(s.bin)]++] = s.interval;
    for (std::size_t b = 0; b < num_bins; ++b) {
      const std::size_t first = spill_start_[b], last = spill_start_[b + 1];
      if (first == last) continue;
      window_.clear();
      Profile& p = profiles_[b];
      if (p.start2 < p.end2) window_.push_back({p.start2, p.end2});
      window_.insert(window_.end(), more_.begin() + p.more_begin, more_.begin() + p.more_end);
      window_.insert(window_.end(), by_bin_.begin() + static_cast<std::ptrdiff_t>(first),
                     by_bin_.begin() + static_cast<std::ptrdiff_t>(last));
      const std::size_t n = UniteIntervals(window_);  // >= 1: a spill was added
      p.start2 = window_[0].start2, p.end2 = window_[0].end2;
      p.more_begin = static_cast<int>(more_.size());
      more_.insert(more_.end(), window_.begin() + 1, window_.begin() + n);
      p.more_end = static_cast<int>(more_.size());
    }
    SplitFields();
  }
  // Raw arrays for the cell loop: its uint8 stores may alias anything, so
  // members would be reloaded per cell.
  const Profile* profiles() const { return profiles_.data(); }
  const ShadowInterval* intervals() const { return more_.data(); }
  // The profiles as the cell loop reads them (FirstRanges, set by Finish):
  // 8 bytes a bin, loaded without branches; where many bins have a second
  // range, their second ranges too.
  FirstRanges first_ranges() const { return {first_.data(), second_.empty() ? nullptr : second_.data()}; }

 private:
  void SplitFields() {
    const std::size_t n = profiles_.size();
    // Second ranges inline when at least 1 bin in 16 has one (real sweeps:
    // most do; the synthetic streets: few, and then the one-range loop is
    // cheaper).
    std::size_t with_second = 0;
    for (const Profile& p : profiles_) with_second += p.more_begin < p.more_end;
    const bool two = 16 * with_second >= n && n > 0;
    first_.resize(n);
    second_.resize(two ? n : 0);
    for (std::size_t b = 0; b < n; ++b) {
      const Profile& p = profiles_[b];
      const bool more = p.more_begin < p.more_end;
      if (!two) {
        first_[b] = {p.known ? -p.start2 : p.start2, more ? -p.end2 : p.end2};
        continue;
      }
      first_[b] = {p.known ? -p.start2 : p.start2, p.end2};
      const ShadowInterval next = more ? more_[p.more_begin] : ShadowInterval{};
      second_[b] = {next.start2, p.more_end - p.more_begin > 1 ? -next.end2 : next.end2};
    }
  }

  struct Spilled {
    int bin;
    ShadowInterval interval;
  };
  std::vector<Profile> profiles_;
  std::vector<Spilled> spilled_;
  std::vector<std::size_t> spill_start_, spill_next_;  // Finish's counting sort
  std::vector<ShadowInterval> by_bin_;
  std::vector<ShadowInterval> more_, window_;
  std::vector<FirstRange> first_, second_;
};

// The keyframe's sweep, classified: its hidden ranges and the azimuth bins
// of its origin.
struct KeyframeShadows {
  const Profile* profiles;
  const ShadowInterval* intervals;
  FirstRanges first_ranges;  // KeyframeProfiles
  float origin_x, origin_y;  // cells
  int per_quadrant;
};

// The keyframe's state of n cells with centres (centre_x[k], CentreY(centre_y, k))
// in grid cells into out[k]; bins: scratch of n. All in bin quadrant
// `quadrant` (AzimuthBins::Of), or each in its own for quadrant < 0. The one
// classification loop of both passes (every cell, half a row at a time, or
// the listed cells).
template <typename CentreYs>
void ClassifyKeyframe(const KeyframeShadows& key, int quadrant, const float* centre_x,
                      CentreYs centre_y, std::size_t n, int* bins, std::uint8_t* out) {
  const float fox = key.origin_x, foy = key.origin_y;
  const int per_quadrant = key.per_quadrant;
  const float per_quadrant_f = static_cast<float>(per_quadrant);
  // The bins first, in loops the compiler vectorises: AzimuthBins::Of's
  // formula, its zero-length guard as a floor on the sum.
  if (quadrant >= 0) {
    // One quadrant: no per-cell sign tests.
    const bool right = quadrant == 0 || quadrant == 3;  // dx >= 0
    const bool up = quadrant <= 1;                      // dy >= 0
    const bool odd = right != up;
    const int base = quadrant * per_quadrant;
    for (std::size_t k = 0; k < n; ++k) {
      const float ax = std::abs(centre_x[k] - fox);
      const float ay = std::abs(CentreY(centre_y, k) - foy);
      const float sum = std::max(ax + ay, 1e-30f);
      const float t = (odd ? ax : ay) / sum;
      bins[k] = base + std::min(per_quadrant - 1, static_cast<int>(t * per_quadrant_f));
    }
  } else {
    for (std::size_t k = 0; k < n; ++k)
      bins[k] = AzimuthBins::OfFinite(centre_x[k] - fox, CentreY(centre_y, k) - foy, per_quadrant,
                                      per_quadrant_f);
  }
  // Against each bin's first hidden range, or first two (FirstRangeStates,
  // lidar_trace.cc); then the few cells outside them whose bin has more.
  const FirstRanges& first = key.first_ranges;
  if ((FirstRangeStates(first, fox, foy, centre_x, centre_y, n, bins, out) & kMoreRanges) == 0) return;
  const Profile* profiles = key.profiles;
  const ShadowInterval* intervals = key.intervals;
  const int tested = first.second != nullptr ? 1 : 0;  // of the bin's more ranges, by the kernel
  for (std::size_t k = 0; k < n; ++k) {
    if ((out[k] & kMoreRanges) == 0) continue;
    const float dx = centre_x[k] - fox, dy = CentreY(centre_y, k) - foy;
    const float range2 = dx * dx + dy * dy;
    const Profile& p = profiles[bins[k]];
    bool hidden = false;
    for (int i = p.more_begin + tested; i < p.more_end; ++i)
      hidden |= (range2 >= intervals[i].start2) & (range2 < intervals[i].end2);
    out[k] = hidden ? kHidden : static_cast<std::uint8_t>(out[k] & ~kMoreRanges);
  }
}

// Column where dx = col + 0.5 - fox turns >= 0 (the float test of the cell loops).
int FirstColumnRightOf(float fox, int size) {
  int split = 0;
  while (split < size && static_cast<float>(split) + 0.5f - fox < 0) ++split;
  return split;
}

// A sweep's origin in grid cells.
Eigen::Vector2d OriginInCells(const SweepView& sweep, const ObservationGrid& grid,
                              double* origin_z = nullptr) {
  const Eigen::Vector3d origin = sweep.world_from_points * sweep.origin_in_points;
  if (origin_z != nullptr) *origin_z = origin.z();
  const double inv_res = 1.0 / grid.resolution_m;
  return {(origin.x() - grid.x_min_m) * inv_res, (origin.y() - grid.y_min_m) * inv_res};
}

// The shadow rule on every cell of the grid (cells == nullptr) or on the
// listed cells only (sampled_grids): the same per-cell arithmetic either way.
void TraceShadows(std::span<const SweepView> sweeps, const TraceOptions& options,
                  const PointColumns& world, const std::vector<int>& ground_cells,
                  const GroundHeight& ground, const CellList* cells, ObservationGrid* grid,
                  TraceStats* stats) {
  const int size = grid->size;
  const std::size_t num_states = cells != nullptr ? cells->size() : grid->observed.size();
  thread_local std::vector<std::uint8_t> state;
  state.assign(num_states, kUndecided);
  thread_local SweepShadows shadows;
  thread_local BoxShadows boxes;
  thread_local KeyframeProfiles keyframe;
  // Per half row of the full pass, or per chunk of listed cells (kept in L1).
  constexpr std::size_t kChunk = 1024;
  thread_local std::vector<int> bins_scratch;
  thread_local std::vector<float> row_x;
  const AzimuthBins bins(options.azimuth_bin_rad);
  std::size_t first = 0;
  for (std::size_t s = 0; s < sweeps.size(); ++s) {
    double oz = 0;
    const Eigen::Vector2d origin = OriginInCells(sweeps[s], *grid, &oz);
    const double ox = origin.x(), oy = origin.y();
    const std::size_t count = sweeps[s].points.size();
    shadows.Build(world, ground_cells, first, count, ground, bins, ox, oy, oz, options,
                  grid->resolution_m, stats);
    first += count;
    const float fox = static_cast<float>(ox), foy = static_cast<float>(oy);
    if (s == 0) {
      keyframe.Start(shadows, bins.count());
      boxes.Build(options.keyframe_boxes, *grid, bins, ox, oy, oz,
                  [](int b, const ShadowInterval& interval) { keyframe.Add(b, interval); });
      keyframe.Finish();
      const KeyframeShadows key{keyframe.profiles(), keyframe.intervals(), keyframe.first_ranges(), fox, foy,
                                bins.per_quadrant()};
      if (cells != nullptr) {
        bins_scratch.resize(kChunk);
        for (std::size_t k = 0; k < num_states; k += kChunk)  // each cell in its own quadrant
          ClassifyKeyframe(key, -1, cells->centre_x.data() + k, cells->centre_y.data() + k,
                           std::min(kChunk, num_states - k), bins_scratch.data(), state.data() + k);
      } else {
        bins_scratch.resize(size);
        row_x.resize(size);
        for (int col = 0; col < size; ++col) row_x[col] = static_cast<float>(col) + 0.5f;
        const int split = FirstColumnRightOf(fox, size);
        // Each row's cells [begin, end); the rest are never read: final
        // (kHidden), so that earlier sweeps skip them too.
        thread_local std::vector<int> span_begin, span_end;
        const bool spans = options.classify_only_sampled_rows && !options.sampled_grids.empty();
        if (spans) SampledRowSpans(*grid, options.sampled_grids, &span_begin, &span_end);
        for (int row = 0; row < size; ++row) {
          const float centre_y = static_cast<float>(row) + 0.5f;
          const bool up = centre_y - foy >= 0;
          std::uint8_t* out = state.data() + static_cast<std::size_t>(row) * size;
          const int begin = spans ? span_begin[row] : 0, end = spans ? std::max(begin, span_end[row]) : size;
          if (begin >= end) {
            std::memset(out, kHidden, size);
            continue;
          }
          std::memset(out, kHidden, begin);
          std::memset(out + end, kHidden, size - end);
          const int left_end = std::min(split, end), right_begin = std::max(split, begin);
          if (begin < left_end)
            ClassifyKeyframe(key, up ? 1 : 2, row_x.data() + begin, centre_y, left_end - begin,
                             bins_scratch.data(), out + begin);
          if (right_begin < end)
            ClassifyKeyframe(key, up ? 0 : 3, row_x.data() + right_begin, centre_y, end - right_begin,
                             bins_scratch.data(), out + right_begin);
        }
      }
      continue;
    }
    // Earlier sweeps: only the cells the keyframe left undecided.
    auto observe = [&](std::uint8_t* p, float centre_x, float centre_y) {
      const float dx = centre_x - fox, dy = centre_y - foy;
      if (shadows.Classify(bins.Of(dx, dy), dx * dx + dy * dy) == 0) *p = kSeen;
    };
    if (cells != nullptr) {
      for (std::size_t k = 0; k < num_states; ++k)
        if (state[k] == kUndecided) observe(&state[k], cells->centre_x[k], cells->centre_y[k]);
      continue;
    }
    for (int row = 0; row < size; ++row) {
      // Few cells are undecided; memchr skips the rest.
      std::uint8_t* out = state.data() + static_cast<std::size_t>(row) * size;
      std::uint8_t* const row_end = out + size;
      const float centre_y = static_cast<float>(row) + 0.5f;
      for (auto* p = static_cast<std::uint8_t*>(std::memchr(out, kUndecided, size)); p != nullptr;
           p = static_cast<std::uint8_t*>(std::memchr(p + 1, kUndecided, row_end - p - 1))) {
        observe(p, static_cast<float>(p - out) + 0.5f, centre_y);
        if (p + 1 == row_end) break;
      }
    }
  }
  const std::uint8_t* final_state = state.data();
  if (cells != nullptr) {
    // Straight into the sampled grids' masks; cells outside the trace stay 0.
    for (std::size_t g = 0; g + 1 < cells->grid_first.size(); ++g) {
      Mask& mask = grid->sampled.emplace_back(options.sampled_grids[g].spec, 0);
      std::uint8_t* out = mask.data();
      const std::uint32_t* index = cells->mask_index.data();
      for (std::size_t k = cells->grid_first[g]; k < cells->grid_first[g + 1]; ++k)
        out[index[k]] = final_state[k] == kSeen;
    }
  } else {
    std::uint8_t* observed = grid->observed.data();
    for (std::size_t i = 0; i < num_states; ++i) observed[i] = final_state[i] == kSeen;
  }
}

// Whether classifying only the cells of `sampled` beats the full pass over
// `num_cells`: a listed cell costs about twice a cell of the full pass (its
// centre is stored and loaded, its state scattered), so when the grids hold
// at most a quarter of the cells (an ego grid at 0.5 m holds 12 % of its
// 0.25 m trace; six camera grids hold about all of theirs).
bool SparseIsCheaper(std::span<const SampledGrid> sampled, std::size_t num_cells) {
  if (sampled.empty()) return false;
  std::size_t upper_bound = 0;  // distinct cells read, at most
  for (const SampledGrid& g : sampled)
    upper_bound += static_cast<std::size_t>(g.spec.rows) * static_cast<std::size_t>(g.spec.cols);
  return 4 * upper_bound <= num_cells;
}

// The cells of `grid` that `sampled` reads, in the grids' walk order.
// Flattened: the walk is a template of lidar_trace.h, outside the AVX2
// region, whose own instance could not inline the visitor compiled for AVX2
// (a call per cell); flattened, walk and visitor compile as part of this
// function.
[[gnu::flatten]] const CellList& SampledCells(const ObservationGrid& grid,
                                                std::span<const SampledGrid> sampled) {
  thread_local CellList cells;
  std::size_t capacity = 0;  // every cell of every grid, at most
  for (const SampledGrid& g : sampled)
    capacity += static_cast<std::size_t>(g.spec.rows) * static_cast<std::size_t>(g.spec.cols);
  // Sized once and written through pointers: no capacity test per cell.
  cells.mask_index.resize(capacity);
  cells.centre_x.resize(capacity);
  cells.centre_y.resize(capacity);
  cells.grid_first.assign(1, 0);
  std::uint32_t* mask_index = cells.mask_index.data();
  float* centre_x = cells.centre_x.data();
  float* centre_y = cells.centre_y.data();
  std::size_t n = 0;
  for (const SampledGrid& g : sampled) {
    ForEachSampledGridCell(grid, g.spec, g.world_from_bev, g.point, g.cells_read,
                           [&](std::size_t index, int col, int row) {
                             mask_index[n] = static_cast<std::uint32_t>(index);
                             centre_x[n] = static_cast<float>(col) + 0.5f;
                             centre_y[n] = static_cast<float>(row) + 0.5f;
                             ++n;
                           });
    cells.grid_first.push_back(n);
  }
  cells.mask_index.resize(n);
  cells.centre_x.resize(n);
  cells.centre_y.resize(n);
  return cells;
}

}  // namespace

ObservationGrid Trace(std::span<const SweepView> sweeps, const TraceOptions& options,
                      TraceStats* stats) {
  ObservationGrid grid;
  grid.resolution_m = options.resolution_m;
  grid.size = static_cast<int>(std::ceil(2 * options.half_extent_m / options.resolution_m));
  const std::size_t num_cells = static_cast<std::size_t>(grid.size) * grid.size;
  const bool sparse = options.rule == VisibilityRule::kShadow && !sweeps.empty() &&
                      SparseIsCheaper(options.sampled_grids, num_cells);
  if (!sparse) grid.observed.assign(num_cells, 0);
  if (sweeps.empty()) {
    for (const SampledGrid& g : options.sampled_grids) grid.sampled.emplace_back(g.spec, 0);
    return grid;
  }
  const Eigen::Vector3d centre = sweeps[0].world_from_points * sweeps[0].origin_in_points;
  grid.x_min_m = centre.x() - 0.5 * grid.size * grid.resolution_m;
  grid.y_min_m = centre.y() - 0.5 * grid.size * grid.resolution_m;
  const double extent_m = grid.size * grid.resolution_m;

  // Points in the world frame once, as floats (the grid is 120 m wide, so
  // float keeps ~10 um); coordinates relative to the grid's lower corner.
  std::size_t total = 0;
  for (const SweepView& s : sweeps) total += s.points.size();
  thread_local PointColumns world;
  thread_local std::vector<int> ground_cells;  // each point's coarse ground cell
  world.Resize(total);
  ground_cells.resize(total);
  GroundHeight ground(extent_m, options.ground_cell_m, options.ground_radius_cells);
  std::size_t k = 0;
  for (const SweepView& s : sweeps) {
    Eigen::Isometry3d grid_from_points = s.world_from_points;
    grid_from_points.translation() -= Eigen::Vector3d(grid.x_min_m, grid.y_min_m, 0);
    const Eigen::Matrix3f rotation = grid_from_points.linear().cast<float>();
    const Eigen::Vector3f translation = grid_from_points.translation().cast<float>();
    for (const Eigen::Vector3f& p : s.points) {
      const Eigen::Vector3f w = rotation * p + translation;
      world.x[k] = w.x(), world.y[k] = w.y(), world.z[k] = w.z();
      ++k;
    }
  }
  ground.AddAll(world, ground_cells.data());
  ground.Finish();

  TraceStats local;
  if (options.rule == VisibilityRule::kGroundTrace)
    TraceGroundBand(sweeps, options, world, ground, &grid, &local);
  else if (!sparse)
    TraceShadows(sweeps, options, world, ground_cells, ground, nullptr, &grid, &local);
  else {
    const CellList& cells = SampledCells(grid, options.sampled_grids);
    TraceShadows(sweeps, options, world, ground_cells, ground, &cells, &grid, &local);
  }
  if (!sparse)
    for (const SampledGrid& g : options.sampled_grids)
      grid.sampled.push_back(ReadObserved(grid, g.spec, g.world_from_bev, g.point, g.cells_read));
  if (stats != nullptr) {
    *stats = local;
    stats->num_points = static_cast<int>(total);
  }
  return grid;
}
