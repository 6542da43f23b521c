#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace bev::pipeline {

// What happened to one work item.
enum class ItemOutcome { kDone, kSkipped, kFailed };

struct ItemFailure {
  std::size_t index = 0;
  std::string message;
  bool bad_input = false;  // an InputError (exit 2), not our own or an I/O failure
};

struct ParallelReport {
  std::size_t done = 0;
  std::size_t skipped = 0;
  std::size_t failed = 0;
  bool interrupted = false;           // stopped early by SIGINT/SIGTERM or a failure
  std::vector<ItemFailure> failures;  // sorted by index, so reports are deterministic
};

struct ParallelOptions {
  int jobs = 0;             // 0 = every core
  bool keep_going = false;  // false: stop taking new items after the first failure
};

// Runs `work(i)` for i in [0, count) on `jobs` threads. Items are claimed in
// index order; each item must write its own outputs, so completion order never
// changes what ends up on disk. An exception from `work` marks the item failed
// with its what() text. SIGINT/SIGTERM stop new items from starting; the items
// in flight finish, so a rerun resumes cleanly. `on_item` runs after each item.
ParallelReport RunParallel(std::size_t count, const std::function<ItemOutcome(std::size_t)>& work,
                           const ParallelOptions& options,
                           const std::function<void()>& on_item = {});

// Number of worker threads `jobs` resolves to.
int ResolveJobs(int jobs);

}  // namespace bev::pipeline
