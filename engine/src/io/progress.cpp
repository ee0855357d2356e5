#include "io/progress.hpp"

#include <unistd.h>

#include <cstdio>

#include <fmt/format.h>

namespace rle::engine {

Progress::Progress(std::string label, std::int64_t total, double interval_seconds, std::string unit, int check_every)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      interval_(interval_seconds),
      check_every_(check_every),
      tty_(::isatty(STDERR_FILENO) == 1),
      start_(Clock::now()),
      last_(start_) {}

bool Progress::due() {
  if (++calls_ % check_every_ != 0) return false;
  const auto now = Clock::now();
  if (std::chrono::duration<double>(now - last_).count() < (tty_ ? 0.25 : interval_)) return false;
  last_ = now;
  return true;
}

void Progress::show(std::int64_t done, std::string_view detail) {
  const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0;
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : 0;
  const std::string line =
      fmt::format("{} {} {}/{} ({:.0f}%)  {:.0f} {}s/s{}{}  ETA {:.0f}s", label_, unit_, done, total_,
                  100.0 * done / total_, rate, unit_, detail.empty() ? "" : "  ", detail, eta);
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
