#include "geom/envelope_index.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>
#include <thread>
#include <vector>

namespace bev::geom {
namespace {

// The plain scan the index must reproduce, box by box in input order.
std::vector<int> BruteForce(const std::vector<Envelope>& boxes, const Envelope& w) {
  std::vector<int> ids;
  for (int id = 0; id < static_cast<int>(boxes.size()); ++id) {
    const Envelope& b = boxes[id];
    if (b.x_max >= w.x_min && b.x_min <= w.x_max && b.y_max >= w.y_min && b.y_min <= w.y_max)
      ids.push_back(id);
  }
  return ids;
}

TEST(EnvelopeIndex, HandPlacedBoxesTouchingCountsInInputOrder) {
  const std::vector<Envelope> boxes = {
      {10, 10, 12, 11},  // 0: right of the window
      {0, 0, 1, 1},      // 1: inside
      {2, 0, 3, 1},      // 2: its left edge on the window's right edge (x = 2)
      {-5, -5, -4, -4},  // 3: far away
      {0.5, 3, 0.5, 3},  // 4: a point box on the window's top edge (y = 3)
      {-1, 1, 5, 1},     // 5: a horizontal segment across the window
  };
  const EnvelopeIndex index(boxes);
  EXPECT_EQ(index.Query({0, 0, 2, 3}), (std::vector<int>{1, 2, 4, 5}));
  EXPECT_EQ(index.Query({3.0000001, 0, 9.9999, 3}), (std::vector<int>{5}));  // just past box 2
  EXPECT_EQ(index.Query({100, 100, 101, 101}), std::vector<int>{});
}

TEST(EnvelopeIndex, EqualsBruteForceOnRandomLines) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> coord(-500, 500);
  std::uniform_real_distribution<double> step(-30, 30);
  std::uniform_int_distribution<int> num_points(1, 8);
  // Random polylines (random walks) and their envelopes, as a map's dividers.
  std::vector<Envelope> boxes;
  for (int i = 0; i < 3000; ++i) {
    double x = coord(rng), y = coord(rng);
    Envelope b{x, y, x, y};
    for (int k = num_points(rng); k > 1; --k) {
      x += step(rng);
      y += step(rng);
      b = {std::min(b.x_min, x), std::min(b.y_min, y), std::max(b.x_max, x), std::max(b.y_max, y)};
    }
    boxes.push_back(b);
  }
  // A few boxes the tree cannot hold: non-finite and inverted bounds.
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  boxes.push_back({-inf, 0, 10, 10});
  boxes.push_back({nan, nan, nan, nan});
  boxes.push_back({20, 20, 10, 10});
  boxes.push_back(boxes[17]);  // a duplicate
  const EnvelopeIndex index(boxes);
  std::uniform_real_distribution<double> size(0, 150);
  int nonempty = 0;
  for (int q = 0; q < 500; ++q) {
    const double x = coord(rng), y = coord(rng);
    const Envelope window{x, y, x + size(rng), y + size(rng)};
    const std::vector<int> want = BruteForce(boxes, window);
    nonempty += !want.empty();
    ASSERT_EQ(index.Query(window), want) << "query " << q;
  }
  EXPECT_GT(nonempty, 100);  // the queries exercise the tree, not only empty answers
  // Windows the tree cannot be probed with fall back to the plain test.
  for (const Envelope& window : {Envelope{-inf, -inf, inf, inf}, Envelope{5, 5, 0, 0},
                                 Envelope{nan, 0, 1, 1}})
    EXPECT_EQ(index.Query(window), BruteForce(boxes, window));
  EXPECT_EQ(index.Query({-inf, -inf, inf, inf}).size(), boxes.size() - 1);  // all but the NaN box
}

TEST(EnvelopeIndex, ConcurrentQueriesAgree) {
  std::vector<Envelope> boxes;
  for (int i = 0; i < 400; ++i) boxes.push_back({1.0 * i, 0, 1.0 * i + 2.5, 1});
  const EnvelopeIndex index(boxes);
  std::vector<std::vector<int>> got(4);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int r = 0; r < 50; ++r) got[t] = index.Query({100.0 + t, 0, 110.0 + t, 1});
    });
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < 4; ++t) {
    std::vector<int> want;
    for (int i = 98 + t; i <= 110 + t; ++i) want.push_back(i);  // i + 2.5 >= 100 + t, i <= 110 + t
    EXPECT_EQ(got[t], want) << "thread " << t;
  }
}

}  // namespace
}  // namespace bev::geom
