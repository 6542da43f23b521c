#include "pipeline/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <stdexcept>

#include "pipeline/progress.h"

namespace bev::pipeline {
namespace {

TEST(RunParallelTest, EveryItemRunsExactlyOnceAtAnyThreadCount) {
  for (int jobs : {1, 2, 5}) {
    std::vector<std::atomic<int>> runs(1000);
    const ParallelReport report = RunParallel(
        runs.size(),
        [&](std::size_t i) {
          runs[i].fetch_add(1);
          return i % 3 == 0 ? ItemOutcome::kSkipped : ItemOutcome::kDone;
        },
        {.jobs = jobs});
    for (const auto& r : runs) EXPECT_EQ(r.load(), 1);
    EXPECT_EQ(report.skipped, 334u);  // 0, 3, ..., 999
    EXPECT_EQ(report.done, 666u);
    EXPECT_FALSE(report.interrupted);
  }
}

TEST(RunParallelTest, KeepGoingRecordsFailuresInIndexOrder) {
  const ParallelReport report = RunParallel(
      100,
      [](std::size_t i) {
        if (i % 10 == 7) throw std::runtime_error("bad item " + std::to_string(i));
        return ItemOutcome::kDone;
      },
      {.jobs = 3, .keep_going = true});
  ASSERT_EQ(report.failed, 10u);
  EXPECT_EQ(report.done, 90u);
  for (std::size_t k = 0; k < report.failures.size(); ++k) {
    EXPECT_EQ(report.failures[k].index, 10 * k + 7);
    EXPECT_EQ(report.failures[k].message, "bad item " + std::to_string(10 * k + 7));
  }
}

TEST(RunParallelTest, WithoutKeepGoingTheRunStopsEarly) {
  const ParallelReport report = RunParallel(
      10000,
      [](std::size_t i) {
        if (i == 5) throw std::runtime_error("boom");
        return ItemOutcome::kDone;
      },
      {.jobs = 1});
  EXPECT_EQ(report.failed, 1u);
  EXPECT_EQ(report.done, 5u);  // one thread: items 0..4 ran, nothing after the failure
  EXPECT_TRUE(report.interrupted);
}

TEST(ProgressTest, DurationsPrintAsHoursMinutesSeconds) {
  EXPECT_EQ(Progress::FormatDuration(0), "0:00:00");
  EXPECT_EQ(Progress::FormatDuration(3725.4), "1:02:05");
  EXPECT_EQ(Progress::FormatDuration(NAN), "--:--");
}

}  // namespace
}  // namespace bev::pipeline
