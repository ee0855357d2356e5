// Gymnasium's gymnasium.envs.box2d.lunar_lander.heuristic (discrete actions), the controller its
// lunar_lander.py ships: a PD controller of the angle and the hover height from the observation.
// The parity test and tools/lunar_physics play it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>

namespace rle::lunar_lander {

inline std::int64_t heuristic(std::span<const float> s) {
  double angle_targ = s[0] * 0.5 + s[2] * 1.0;  // angle should point towards the centre
  angle_targ = std::clamp(angle_targ, -0.4, 0.4);
  const double hover_targ = 0.55 * std::abs(s[0]);  // target height grows with the horizontal offset
  double angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
  double hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
  if (s[6] != 0 || s[7] != 0) {  // legs have contact
    angle_todo = 0;
    hover_todo = -s[3] * 0.5;
  }
  if (hover_todo > std::abs(angle_todo) && hover_todo > 0.05) return 2;
  if (angle_todo < -0.05) return 3;
  if (angle_todo > +0.05) return 1;
  return 0;
}

}  // namespace rle::lunar_lander
