// Where the training loop stands: everything besides the components' own state that a resumed
// run needs to go on exactly as the uninterrupted one. Saved in checkpoints (train/checkpoint.hpp).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "rle/bytes.hpp"

namespace rle::engine {

struct Counters {
  std::int64_t t = 0;  // environment steps taken
  std::int64_t episode = 0, update = 0, skipped_updates = 0, episode_length = 0;
  double episode_return = 0, return_sum = 0;
  double best_return = -std::numeric_limits<double>::infinity(), last_return = std::nan("");
  std::int64_t best_episode = -1, best_step = 0;
  std::vector<double> recent;                        // the last 20 returns, for the progress line
  std::vector<float> obs;                            // the current observation
  std::vector<std::int32_t> actions;                 // every action so far: replaying them restores the environment
  std::int64_t evaluations = 0, best_eval_step = 0;  // greedy evaluations during training so far
  double best_eval = -std::numeric_limits<double>::infinity();
  std::int64_t episodes_csv_size = 0, updates_csv_size = 0, evals_csv_size = 0, tensorboard_size = 0;
  std::string tensorboard_file;  // the run's one event file, under tensorboard/
  double train_seconds = 0;      // over every segment of a resumed run
  std::int64_t segments = 1;

  void save(ByteWriter& out) const {
    for (auto v : {t, episode, update, skipped_updates, episode_length, best_episode, best_step, evaluations,
                   best_eval_step, episodes_csv_size, updates_csv_size, evals_csv_size, tensorboard_size, segments})
      out.put(v);
    out.put_string(tensorboard_file);
    for (auto v : {episode_return, return_sum, best_return, last_return, best_eval, train_seconds}) out.put(v);
    out.put_vector(recent), out.put_vector(obs), out.put_vector(actions);
  }
  void load(ByteReader& in) {
    for (auto* v :
         {&t, &episode, &update, &skipped_updates, &episode_length, &best_episode, &best_step, &evaluations,
          &best_eval_step, &episodes_csv_size, &updates_csv_size, &evals_csv_size, &tensorboard_size, &segments})
      *v = in.get<std::int64_t>();
    tensorboard_file = in.get_string();
    for (auto* v : {&episode_return, &return_sum, &best_return, &last_return, &best_eval, &train_seconds})
      *v = in.get<double>();
    recent = in.get_vector<double>(), obs = in.get_vector<float>(), actions = in.get_vector<std::int32_t>();
  }
};

}  // namespace rle::engine
