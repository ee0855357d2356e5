#include "io/progress.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include <fmt/format.h>

namespace rle::engine {

Progress::Progress(std::string label, std::int64_t total_steps, double interval_seconds)
    : label_(std::move(label)),
      total_(total_steps),
      interval_(interval_seconds),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(Clock::now()),
      last_(start_) {}

void Progress::update(std::int64_t step, double mean_recent_return, double explore_value,
                      const std::string& value_name) {
  if (step % 256 != 0) return;
  const auto now = Clock::now();
  const double since_last = std::chrono::duration<double>(now - last_).count();
  if (since_last < (tty_ ? 0.25 : interval_)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(step) / elapsed : 0;
  const double eta = rate > 0 ? static_cast<double>(total_ - step) / rate : 0;
  const std::string ret = std::isnan(mean_recent_return) ? "-" : fmt::format("{:.1f}", mean_recent_return);
  const std::string line =
      fmt::format("{} step {}/{} ({:.0f}%)  {:.0f} steps/s  return {}  {} {:.3f}  ETA {:.0f}s", label_, step, total_,
                  100.0 * step / total_, rate, ret, value_name, explore_value, eta);
  if (tty_) {
    std::fprintf(stderr, "\r%s\x1b[K", line.c_str());
    drawn_ = true;
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

void Progress::finish() {
  if (drawn_) std::fprintf(stderr, "\r\x1b[K");
  drawn_ = false;
}

}  // namespace rle::engine
