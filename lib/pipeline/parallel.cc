#include "pipeline/parallel.h"

#include <algorithm>
#include <csignal>
#include <exception>
#include <mutex>
#include <thread>

#include "core/input_error.h"

namespace bev::pipeline {
namespace {

std::atomic<bool> g_stop_requested{false};

extern "C" void RequestStop(int) { g_stop_requested.store(true); }

// Installs stop-on-signal handlers for the duration of a run, restoring the old ones after.
class SignalScope {
 public:
  SignalScope() {
    g_stop_requested.store(false);
    old_int_ = std::signal(SIGINT, RequestStop);
    old_term_ = std::signal(SIGTERM, RequestStop);
  }
  ~SignalScope() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }

 private:
  void (*old_int_)(int);
  void (*old_term_)(int);
};

}  // namespace

int ResolveJobs(int jobs) {
  if (jobs > 0) return jobs;
  return std::max(1u, std::thread::hardware_concurrency());
}

ParallelReport RunParallel(std::size_t count, const std::function<ItemOutcome(std::size_t)>& work,
                           const ParallelOptions& options, const std::function<void()>& on_item) {
  SignalScope signals;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> abort{false};
  std::mutex mutex;
  ParallelReport report;

  auto worker = [&] {
    while (!abort.load() && !g_stop_requested.load()) {
      const std::size_t index = next.fetch_add(1);
      if (index >= count) return;
      ItemOutcome outcome;
      std::string message;
      bool bad_input = false;
      try {
        outcome = work(index);
      } catch (const InputError& e) {
        outcome = ItemOutcome::kFailed;
        message = e.what();
        bad_input = true;
      } catch (const std::exception& e) {
        outcome = ItemOutcome::kFailed;
        message = e.what();
      }
      {
        std::lock_guard lock(mutex);
        switch (outcome) {
          case ItemOutcome::kDone: ++report.done; break;
          case ItemOutcome::kSkipped: ++report.skipped; break;
          case ItemOutcome::kFailed:
            ++report.failed;
            report.failures.push_back({index, message, bad_input});
            if (!options.keep_going) abort.store(true);
            break;
        }
      }
      if (on_item) on_item();
    }
  };

  const int jobs = std::min<int>(ResolveJobs(options.jobs), std::max<std::size_t>(count, 1));
  std::vector<std::thread> threads;
  for (int i = 1; i < jobs; ++i) threads.emplace_back(worker);
  worker();
  for (std::thread& t : threads) t.join();

  std::sort(report.failures.begin(), report.failures.end(),
            [](const ItemFailure& a, const ItemFailure& b) { return a.index < b.index; });
  report.interrupted = report.done + report.skipped + report.failed < count;
  return report;
}

}  // namespace bev::pipeline
