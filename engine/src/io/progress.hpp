// Progress of a run on stderr: a live line on a terminal, plain periodic lines otherwise.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace rle::engine {

class Progress {
 public:
  Progress(std::string label, std::int64_t total_steps, double interval_seconds);
  // Cheap to call every step: it looks at the clock only now and then.
  void update(std::int64_t step, double mean_recent_return, double explore_value, const std::string& value_name);
  void finish();

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  std::int64_t total_;
  double interval_;
  bool tty_;
  Clock::time_point start_, last_;
  bool drawn_ = false;
};

}  // namespace rle::engine
