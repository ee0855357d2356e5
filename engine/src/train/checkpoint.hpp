// checkpoint.rle: what a stopped run needs to go on exactly as the uninterrupted one would have.
// The online and target networks, Adam's state, LibTorch's generator and the engine's two PCG64
// streams, the replay buffer, and the loop's counters (with every action taken, which restore the
// environment). It starts with the identity of what wrote it and ends with a SHA-256 of its bytes,
// so that a checkpoint of another config, plugin version or engine build, or a truncated or
// altered one, is refused.
#pragma once

#include <filesystem>
#include <string>

namespace rle {
class Generator;
class QNetwork;
class ReplayBuffer;
}  // namespace rle

namespace rle::engine {

class Adam;
struct Counters;
struct Plan;

// The parts of a training run a checkpoint holds, by reference.
struct TrainingState {
  const Plan& plan;  // its plugins, named in errors
  QNetwork& online;
  QNetwork& target;
  Adam& optimizer;
  Generator& explore_stream;
  Generator& replay_stream;
  ReplayBuffer& replay;
  Counters& counters;
};

// What a checkpoint must agree with to be resumed: the engine build, the resolved config (its hash)
// and every plugin's version.
std::string checkpoint_identity(const Plan& plan, std::int64_t max_episode_steps);

// Written to a temporary file, synced and renamed over `file`.
void write_checkpoint(const std::filesystem::path& file, const std::string& identity, const TrainingState& state);
// Restores `state`; BadInput naming the file if it is no checkpoint of `identity` or is damaged.
void read_checkpoint(const std::filesystem::path& file, const std::string& identity, const TrainingState& state);

}  // namespace rle::engine
