#include "setup/engine_tables.hpp"

namespace rle::engine {

const KeyTable<ExperimentConfig>& experiment_table() {
  static const auto table = [] {
    KeyTable<ExperimentConfig> t;
    using E = ExperimentConfig;
    t.add("name", &E::name, "", "run name; the run directory is OUT/NAME/seed_SEED (default: the config file's stem)");
    t.add("label", &E::label, "",
          "the experiment the run belongs to in engine report, table and tools/plot, across environments "
          "(default: the run name)");
    t.add("seed", &E::seed, 0, "seeds the first env reset, exploration, replay sampling and network init").min(0);
    t.add("total_timesteps", &E::total_timesteps, 100'000, "environment steps to train for").min(1);
    t.add("eval_episodes", &E::eval_episodes, 20, "greedy episodes of the final model at the end of the run").min(0);
    t.add("eval_freq", &E::eval_freq, 0,
          "environment steps between greedy evaluations during training, logged in evals.csv (0: none)")
        .min(0);
    t.add("eval_freq_episodes", &E::eval_freq_episodes, 5, "greedy episodes of each evaluation during training").min(1);
    t.add("progress_interval", &E::progress_interval, 10.0,
          "seconds between progress lines when stderr is not a terminal")
        .greater_than(0);
    t.add("checkpoint_interval", &E::checkpoint_interval, 10'000,
          "environment steps between checkpoints (0: only when stopped by a signal)")
        .min(0);
    return t;
  }();
  return table;
}

const KeyTable<AgentConfig>& agent_table() {
  static const auto table = [] {
    KeyTable<AgentConfig> t;
    using A = AgentConfig;
    t.add("learning_rate", &A::learning_rate, 1e-4, "Adam step size").greater_than(0);
    t.add("adam_eps", &A::adam_eps, 1e-8, "Adam epsilon").greater_than(0);
    t.add("batch_size", &A::batch_size, 32, "transitions per gradient step").min(1);
    t.add("gamma", &A::gamma, 0.99, "discount factor").min(0).max(1);
    t.add("tau", &A::tau, 1.0, "target update coefficient: 1 copies (hard update), < 1 is Polyak averaging")
        .greater_than(0)
        .max(1);
    t.add("train_freq", &A::train_freq, 4, "train every train_freq environment steps").min(1);
    t.add("gradient_steps", &A::gradient_steps, 1,
          "gradient steps per training round; -1: as many as env steps since the last")
        .min(-1);
    t.add("learning_starts", &A::learning_starts, 100, "environment steps before training starts").min(0);
    t.add("target_update_interval", &A::target_update_interval, 10'000, "environment steps between target updates")
        .min(1);
    t.add("max_grad_norm", &A::max_grad_norm, 10.0, "gradient clipping by global norm").greater_than(0);
    t.add("loss", &A::loss, "mse", "TD loss: mse (the paper) or huber (SB3)").one_of({"mse", "huber"});
    t.add("double_q", &A::double_q, true,
          "double DQN target (online argmax, target value); false: max over the target network");
    t.add("bootstrap_on_truncation", &A::bootstrap_on_truncation, true,
          "bootstrap from the last state of a time-limited episode; false treats it as terminal (the paper's code)");
    t.add("skip_nonfinite_updates", &A::skip_nonfinite_updates, false,
          "skip a gradient step whose loss or Q-value is not finite instead of stopping the run");
    t.add("fast_act", &A::fast_act, true,
          "act through the network's batch-1 fast path when it has one (false: through forward(); they agree to "
          "1e-6, so only a near-tie can flip an action)");
    t.add("eval_mode", &A::eval_mode, true,
          "networks in eval mode (dropout off) when acting and computing TD targets; false: train mode throughout "
          "(the paper's code)");
    t.add("best_model", &A::best_model, "train_episode",
          "what model_best.pt holds: the model after the best training episode (the paper's), or the one of the best "
          "greedy evaluation during training (eval, needs experiment.eval_freq)")
        .one_of({"train_episode", "eval"});
    return t;
  }();
  return table;
}

const KeyTable<EnvLimits>& env_limits_table() {
  static const auto table = [] {
    KeyTable<EnvLimits> t;
    t.add("max_episode_steps", &EnvLimits::max_episode_steps, 0,
          "time limit (truncation); 0: the environment's own default")
        .min(0);
    return t;
  }();
  return table;
}

}  // namespace rle::engine
