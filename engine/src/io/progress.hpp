// Progress of a run on stderr: a live line on a terminal, plain periodic lines otherwise.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

namespace rle::engine {

class Progress {
 public:
  // `unit`: what is counted ("step"); the clock is read on every `check_every`-th call of due().
  Progress(std::string label, std::int64_t total, double interval_seconds, std::string unit = "step",
           int check_every = 256);
  // Whether the line is due again: cheap enough to ask every step.
  bool due();
  // The line: label, count done of the total, rate, `detail`, ETA.
  void show(std::int64_t done, std::string_view detail = {});
  void finish();

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_, unit_;
  std::int64_t total_;
  double interval_;
  int check_every_, calls_ = 0;
  bool tty_;
  Clock::time_point start_, last_;
  bool drawn_ = false;
};

}  // namespace rle::engine
