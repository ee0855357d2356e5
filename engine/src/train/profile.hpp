// Wall time of the training loop by phase, for summary.json's timing.profile_s (the last segment's,
// if the run was resumed): each step of the loop times itself with one scoped Timed.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>

namespace rle::engine {

class Profile {
 public:
  enum Phase {
    acting,
    environment,
    replay,
    target_forward,
    forward,
    backward,
    optimizer,
    records,
    evaluation,
    checkpoints,
    kPhases
  };
  static constexpr std::array<const char*, kPhases> kNames = {
      "acting",   "environment", "replay",  "target_forward", "forward_loss",
      "backward", "optimizer",   "records", "evaluation",     "checkpoints"};

  // Charges the time from its making to its end of scope to one phase.
  class [[nodiscard]] Timed {
   public:
    Timed(Profile& profile, Phase phase) : profile_(profile), phase_(phase), start_(Clock::now()) {}
    ~Timed() { profile_.seconds_[phase_] += std::chrono::duration<double>(Clock::now() - start_).count(); }
    Timed(const Timed&) = delete;
    Timed& operator=(const Timed&) = delete;

   private:
    Profile& profile_;
    Phase phase_;
    std::chrono::steady_clock::time_point start_;
  };

  Timed time(Phase phase) { return Timed(*this, phase); }
  double seconds(int phase) const { return seconds_[static_cast<std::size_t>(phase)]; }

 private:
  using Clock = std::chrono::steady_clock;
  std::array<double, kPhases> seconds_{};
};

}  // namespace rle::engine
