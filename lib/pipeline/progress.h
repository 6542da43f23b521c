#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace bev::pipeline {

// A progress line for long runs: "label nuscenes  1234/34149 (3.6%)  812.4/s  ETA 0:00:40".
// On a terminal it redraws one line; otherwise it prints a line every few seconds
// so logs (Slurm, CI) stay readable. Thread-safe.
class Progress {
 public:
  Progress(std::string what, std::uint64_t total, std::FILE* out = stderr, bool enabled = true);
  // Call once per finished item (done, skipped and failed alike).
  void Advance(std::uint64_t count = 1);
  // Prints the final line (always, when enabled).
  void Finish();

  static std::string FormatDuration(double seconds);

 private:
  void PrintLocked(bool final_line);

  std::string what_;
  std::uint64_t total_;
  std::FILE* out_;
  bool enabled_;
  bool tty_;
  std::uint64_t done_ = 0;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
  std::mutex mutex_;
};

}  // namespace bev::pipeline
