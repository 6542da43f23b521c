#include "pipeline/progress.h"

#include <unistd.h>

#include <cmath>

namespace bev::pipeline {

Progress::Progress(std::string what, std::uint64_t total, std::FILE* out, bool enabled)
    : what_(std::move(what)),
      total_(total),
      out_(out),
      enabled_(enabled),
      tty_(::isatty(::fileno(out)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

std::string Progress::FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long total = std::lround(seconds);
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%ld:%02ld:%02ld", total / 3600, total / 60 % 60, total % 60);
  return buffer;
}

void Progress::Advance(std::uint64_t count) {
  std::lock_guard lock(mutex_);
  done_ += count;
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  // Terminals redraw 5x a second; logs get a line every 5 s.
  const auto period = tty_ ? std::chrono::milliseconds(200) : std::chrono::milliseconds(5000);
  if (now - last_print_ >= period) {
    last_print_ = now;
    PrintLocked(false);
  }
}

void Progress::Finish() {
  std::lock_guard lock(mutex_);
  if (enabled_) PrintLocked(true);
}

void Progress::PrintLocked(bool final_line) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  const double eta = rate > 0 ? (total_ - done_) / rate : NAN;
  const double percent = total_ > 0 ? 100.0 * done_ / total_ : 100.0;
  std::fprintf(out_, "%s%s  %llu/%llu (%.1f%%)  %.1f/s  %s %s%s", tty_ ? "\r" : "", what_.c_str(),
               static_cast<unsigned long long>(done_), static_cast<unsigned long long>(total_),
               percent, rate, final_line ? "took" : "ETA",
               FormatDuration(final_line ? elapsed : eta).c_str(),
               tty_ && !final_line ? "   " : "\n");
  std::fflush(out_);
}

}  // namespace bev::pipeline
