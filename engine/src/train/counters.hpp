// Where the training loop stands: everything besides the components' own state that a resumed
// run needs to go on exactly as the uninterrupted one. Saved in checkpoints (train/checkpoint.hpp).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "rle/bytes.hpp"

namespace rle::engine {

struct Counters {
  std::int64_t t = 0;  // environment steps taken
  std::int64_t episode = 0, update = 0, skipped_updates = 0, episode_length = 0;
  double episode_return = 0, return_sum = 0;
  double best_return = -std::numeric_limits<double>::infinity(), last_return = std::nan("");
  std::int64_t best_episode = -1, best_step = 0;
  std::string best_model_sha256;                     // of model_best.pt as last written (none yet: empty)
  std::vector<double> recent;                        // the last 20 returns, for the progress line
  std::vector<float> obs;                            // the current observation
  std::vector<std::int32_t> actions;                 // every action so far: replaying them restores the environment
  std::int64_t evaluations = 0, best_eval_step = 0;  // greedy evaluations during training so far
  double best_eval = -std::numeric_limits<double>::infinity();
  std::int64_t episodes_csv_size = 0, updates_csv_size = 0, evals_csv_size = 0, tensorboard_size = 0;
  std::string tensorboard_file;  // the run's one event file, under tensorboard/
  double train_seconds = 0;      // over every segment of a resumed run
  std::int64_t segments = 1;

  // Every field, once, in the checkpoint's order: what save() writes and load() reads.
  template <class Self, class Visit>
  static void fields(Self& c, Visit visit) {
    visit(c.t), visit(c.episode), visit(c.update), visit(c.skipped_updates), visit(c.episode_length);
    visit(c.episode_return), visit(c.return_sum), visit(c.best_return), visit(c.last_return);
    visit(c.best_episode), visit(c.best_step), visit(c.best_model_sha256);
    visit(c.recent), visit(c.obs), visit(c.actions);
    visit(c.evaluations), visit(c.best_eval_step), visit(c.best_eval);
    visit(c.episodes_csv_size), visit(c.updates_csv_size), visit(c.evals_csv_size), visit(c.tensorboard_size);
    visit(c.tensorboard_file), visit(c.train_seconds), visit(c.segments);
  }
  void save(ByteWriter& out) const {
    fields(*this, [&]<class T>(const T& v) {
      if constexpr (std::is_same_v<T, std::string>) out.put_string(v);
      else if constexpr (requires { v.size(); }) out.put_vector(v);
      else out.put(v);
    });
  }
  void load(ByteReader& in) {
    fields(*this, [&]<class T>(T& v) {
      if constexpr (std::is_same_v<T, std::string>) v = in.get_string();
      else if constexpr (requires { v.size(); }) v = in.get_vector<typename T::value_type>();
      else v = in.get<T>();
    });
  }
};

}  // namespace rle::engine
