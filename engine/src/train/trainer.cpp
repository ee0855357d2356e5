#include "train/trainer.hpp"

#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <optional>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "contracts/acting.hpp"
#include "contracts/checked_environment.hpp"
#include "contracts/components.hpp"
#include "contracts/validate.hpp"
#include "errors.hpp"
#include "io/files.hpp"
#include "io/progress.hpp"
#include "io/run_files.hpp"
#include "io/tensorboard.hpp"
#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/network.hpp"
#include "rle/replay.hpp"
#include "runtime/denormals.hpp"
#include "runtime/stop.hpp"
#include "setup/boundary.hpp"
#include "train/adam.hpp"
#include "train/checkpoint.hpp"
#include "train/counters.hpp"
#include "train/evaluate.hpp"
#include "train/model_io.hpp"
#include "train/profile.hpp"
#include "train/summary.hpp"
#include "train/td_loss.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

using Clock = std::chrono::steady_clock;

// The engine's random streams, all derived from the one experiment seed. The environment takes
// the seed itself at its first reset, exactly as Gymnasium's reset(seed=seed).
struct Streams {
  explicit Streams(std::uint64_t seed)
      : explore(SeedSequence(seed, {1})),
        replay(SeedSequence(seed, {2})),
        network_init(SeedSequence(seed, {3}).generate_state64(1)[0]),
        eval_env_seed(eval_seed(seed)) {}
  Generator explore, replay;
  std::uint64_t network_init, eval_env_seed;
};

// The files a run appends to while it trains: new ones, or on resume the checkpoint's view of them.
// evals.csv only if the run evaluates during training.
struct Records {
  Records(const RunFiles& files, const Counters& c, const std::string& value_name, bool evaluates)
      : episodes(files.episodes()),
        updates(files.updates(), value_name),
        tensorboard(files.tensorboard() / c.tensorboard_file) {
    if (evaluates) evals.emplace(files.evaluations());
  }
  Records(const RunFiles& files, const Counters& c, bool evaluates)
      : episodes(files.episodes(), c.episodes_csv_size),
        updates(files.updates(), c.updates_csv_size),
        tensorboard(EventWriter::resume(files.tensorboard() / c.tensorboard_file, c.tensorboard_size)) {
    if (evaluates) evals.emplace(files.evaluations(), c.evals_csv_size);
  }

  void flush() {
    episodes.flush(), updates.flush(), tensorboard.flush();
    if (evals) evals->flush();
  }

  RecordFile<EpisodeRow> episodes;
  RecordFile<UpdateRow> updates;
  std::optional<RecordFile<EvaluationRow>> evals;
  // TensorBoard scalars under the paper's tags, in one event file that a resumed run cuts back to
  // its checkpoint and continues, as the CSV records.
  EventWriter tensorboard;
};

// A batch sampled from the replay buffer, as tensors over its memory.
struct BatchTensors {
  torch::Tensor observations, next_observations, actions, rewards, discounts, weights;
};

struct UpdateStats {
  float loss, q_mean;
};

struct Loss {
  torch::Tensor loss, predicted;  // the TD loss with its graph, Q(s_i, a_i) without
  UpdateStats stats;
};

torch::Tensor as_tensor(std::span<const float> values, std::int64_t rows) {
  return torch::from_blob(const_cast<float*>(values.data()), {rows, static_cast<std::int64_t>(values.size()) / rows},
                          torch::kFloat32);
}

std::string number(double x) { return fmt::format("{}", x); }

}  // namespace

class Trainer::Impl {
 public:
  Impl(Plan p, int threads)
      : plan_(std::move(p)),
        threads_(threads),
        agent_(plan_.agent_config()),
        experiment_(plan_.experiment_config()),
        streams_(plan_.seed()),
        env_(build_environment()),
        obs_size_(env_.spec().observation.size()),
        n_actions_(env_.spec().action.n),
        max_steps_(plan_.time_limit(env_.spec())),
        acting_(n_actions_) {
    if (max_steps_ <= 0) throw BadInput("env.max_episode_steps: the environment has no default time limit; set one");
    if (agent_.best_by_eval() && experiment_.eval_freq == 0)
      throw BadInput("agent.best_model = \"eval\" needs evaluations during training: set experiment.eval_freq");
    torch::manual_seed(streams_.network_init);
    q_ = make_network(plan_, env_.spec());
    q_target_ = make_network(plan_, env_.spec());
    check_network_output();
    update_target(1.0);
    q_target_->train(!agent_.eval_mode);
    optimizer_ = std::make_unique<Adam>(q_->parameters(), agent_.learning_rate, agent_.adam_eps);
    replay_ = make_replay(plan_, ReplayContext{obs_size_, agent_.gamma, experiment_.total_timesteps});
    explorer_ = make_explorer(plan_, ExplorerContext{experiment_.total_timesteps, n_actions_});
    value_name_ = explorer_->value_name();  // checked by make_explorer
    uses_priorities_ = plugin_call({Kind::replay, plan_.replay.component->name, "uses_priorities()", Stage::build},
                                   [&] { return replay_->uses_priorities(); });
  }

  std::int64_t max_episode_steps() const { return max_steps_; }

  // The paper's Algorithm 2, one environment step per turn of the loop.
  void run(const fs::path& run_dir, bool resume) {
    segment_start_ = Clock::now();
    files_ = RunFiles(run_dir);
    const auto records = resume ? resume_run() : start_run();
    Progress progress(plan_.name() + " seed " + std::to_string(plan_.seed()), experiment_.total_timesteps,
                      experiment_.progress_interval);
    profile_ = Profile();
    while (counters_.t < experiment_.total_timesteps) {
      step_ = counters_.t + 1;
      const double explore_value = schedule_value();
      const std::int64_t action = act();
      const Step step = step_environment(action);
      const bool truncated = store(action, step);
      if (step.terminated || truncated) end_episode(step.terminated, truncated, explore_value, *records);
      train(explore_value, *records);
      update_target();
      if (evaluation_due()) evaluate(*records);
      if (const int signal = stop_requested()) stop(signal, *records, progress);
      if (checkpoint_due()) checkpoint(*records);
      if (progress.due()) progress.show(counters_.t, progress_detail(explore_value));
    }
    finish(*records, progress);
  }

 private:
  // A call into the plugin of `role` while taking the current step.
  template <class Call>
  decltype(auto) call(Kind kind, const Role& role, std::string_view what, Call f) {
    return plugin_call(site(kind, role, what), f);
  }
  PluginCall site(Kind kind, const Role& role, std::string_view what) const {
    return {kind, role.component->name, what, Stage::run, step_};
  }

  double schedule_value() {
    const double value = call(Kind::explorer, plan_.explorer, "value()", [&] { return explorer_->value(counters_.t); });
    require(schedule_violation(value), site(Kind::explorer, plan_.explorer, "value()"));
    return value;
  }

  CheckedEnvironment build_environment() { return {make_environment(plan_), plan_.env.component->name}; }
  EvalPlugins eval_plugins() const { return {plan_.env.component->name, plan_.network.component->name}; }

  // A network that does not map [B, obs] to [B, n_actions] is refused before training.
  void check_network_output() {
    torch::NoGradGuard no_grad;
    const PluginCall forward{Kind::network, plan_.network.component->name, "forward()", Stage::build};
    const auto out = plugin_call(forward, [&] { return q_->forward(torch::zeros({2, obs_size_})); });
    require(output_violation(out.sizes(), 2, n_actions_), forward);
  }

  [[noreturn]] void plugin_fault(const std::string& what) const {
    throw RunFailure(fmt::format("step {}: {}", step_, what));
  }

  void reset_environment(std::optional<std::uint64_t> seed) {
    const auto obs = env_.reset(seed, step_);
    counters_.obs.assign(obs.begin(), obs.end());
  }

  // A fresh run: its resolved config, new records, the environment's first reset with the seed.
  std::unique_ptr<Records> start_run() {
    write_file_atomic(files_.config(), plan_.to_toml(max_steps_));
    counters_.tensorboard_file = event_file_name();
    fs::create_directories(files_.tensorboard());
    auto records = std::make_unique<Records>(files_, counters_, value_name_, experiment_.eval_freq > 0);
    reset_environment(plan_.seed());
    return records;
  }

  // A stopped run: its checkpoint, the environment where it stood, the records cut back to it.
  std::unique_ptr<Records> resume_run() {
    read_checkpoint(files_.checkpoint(), checkpoint_identity(plan_, max_steps_), state());
    // The best model so far is part of the run: it must be whole (it may be newer than the checkpoint).
    if (!counters_.best_model_sha256.empty()) verify_model(files_.model("best"));
    ++counters_.segments;
    restore_environment();
    return std::make_unique<Records>(files_, counters_, experiment_.eval_freq > 0);
  }

  // Replays every action since the first reset: deterministic environments end where they were.
  void restore_environment() {
    env_.reset(plan_.seed(), step_);
    std::int64_t length = 0;
    std::span<const float> obs;
    for (const auto action : counters_.actions) {
      const Step s = env_.step(action, step_);
      obs = s.observation;
      if (s.terminated || ++length >= max_steps_) {
        obs = env_.reset(std::nullopt, step_);
        length = 0;
      }
    }
    const auto& saved = counters_.obs;
    if (length != counters_.episode_length ||
        (!counters_.actions.empty() && !std::equal(obs.begin(), obs.end(), saved.begin(), saved.end())))
      throw RunFailure(
          "environment plugin '" + plan_.env.component->name +
          "' did not replay to the checkpointed state: it is not deterministic given its seed and actions");
  }

  // The explorer's action, from the online network's Q-values if it asks for them; a network with
  // parameter noise acts with new noise at every step.
  std::int64_t act() {
    const auto timed = profile_.time(Profile::acting);
    call(Kind::network, plan_.network, "resample_noise()", [&] { q_->resample_noise(); });
    const QValues q_of_obs = [&] { return q_values(counters_.obs); };
    const std::int64_t action = call(Kind::explorer, plan_.explorer, "act()",
                                     [&] { return explorer_->act(q_of_obs, counters_.t, streams_.explore); });
    require(action_violation(action, n_actions_), site(Kind::explorer, plan_.explorer, "act()"));
    return action;
  }

  // Q(s, .) of the online network for the current observation.
  std::span<const float> q_values(std::span<const float> obs) {
    q_->train(!agent_.eval_mode);
    const auto values = call(Kind::network, plan_.network, "act()", [&] { return acting_(*q_, obs, agent_.fast_act); });
    require(q_values_violation(values, n_actions_), site(Kind::network, plan_.network, "act()"));
    return values;
  }

  Step step_environment(std::int64_t action) {
    const auto timed = profile_.time(Profile::environment);
    return env_.step(action, step_);
  }

  // Counts the step and stores its transition; returns whether the time limit truncated the episode.
  bool store(std::int64_t action, const Step& s) {
    const auto timed = profile_.time(Profile::replay);
    Counters& c = counters_;
    ++c.t;
    ++c.episode_length;
    c.episode_return += s.reward;
    c.actions.push_back(static_cast<std::int32_t>(action));
    const bool truncated = c.episode_length >= max_steps_;
    // `terminated`, or a truncation treated as terminal, stops bootstrapping.
    const Transition transition{
        c.obs,    action, s.reward, s.observation, s.terminated || (truncated && !agent_.bootstrap_on_truncation),
        truncated};
    call(Kind::replay, plan_.replay, "add()", [&] { replay_->add(transition); });
    c.obs.assign(s.observation.begin(), s.observation.end());
    return truncated;
  }

  // The episode's records (and, by the paper's rule, the best model when it beat every return so
  // far), then a reset.
  void end_episode(bool terminated, bool truncated, double explore_value, Records& records) {
    {
      const auto timed = profile_.time(Profile::records);
      Counters& c = counters_;
      records.episodes.add({c.episode, c.t, c.episode_return, c.episode_length, terminated, truncated});
      records.tensorboard.scalar("charts/score", c.episode, static_cast<float>(c.episode_return));
      records.tensorboard.scalar("charts/length", c.episode, static_cast<float>(c.episode_length));
      records.tensorboard.scalar("charts/" + value_name_, c.t, static_cast<float>(explore_value));
      records.flush();
      if (c.episode_return > c.best_return) {  // the paper saves the best training episode's model
        c.best_return = c.episode_return;
        c.best_episode = c.episode;
        c.best_step = c.t;
        if (!agent_.best_by_eval()) c.best_model_sha256 = save_model(*q_, files_.model("best"));
      }
      c.return_sum += c.episode_return;
      c.last_return = c.episode_return;
      c.recent.push_back(c.episode_return);
      if (c.recent.size() > 20) c.recent.erase(c.recent.begin());
      ++c.episode;
      c.episode_return = 0;
      c.episode_length = 0;
    }
    const auto timed = profile_.time(Profile::environment);
    reset_environment(std::nullopt);
  }

  // `gradient_steps` updates every `train_freq` steps once `learning_starts` steps are taken; t
  // counts the environment steps taken, as SB3's num_timesteps.
  void train(double explore_value, Records& records) {
    const Counters& c = counters_;
    if (c.t < agent_.learning_starts || c.t % agent_.train_freq != 0) return;
    const std::int64_t n = agent_.gradient_steps < 0 ? agent_.train_freq : agent_.gradient_steps;
    for (std::int64_t g = 0; g < n; ++g) {
      const std::string what = fmt::format("update {}", c.update);
      const UpdateStats stats = call(Kind::network, plan_.network, what, [&] { return gradient_step(); });
      const auto timed = profile_.time(Profile::records);
      records.updates.add({counters_.update++, c.t, stats.loss, stats.q_mean, explore_value});
      records.tensorboard.scalar("charts/loss", c.t, stats.loss);
      records.tensorboard.scalar("charts/q_values", c.t, stats.q_mean);
    }
  }

  // One gradient step on a sampled batch: y = r + discount * Q_target(s', a*), with
  // a* = argmax_a Q_online(s', a) (double DQN) or argmax_a Q_target(s', a). Networks with parameter
  // noise draw new noise for the step, the online and the target network each their own.
  UpdateStats gradient_step() {
    FlushDenormals ftz;
    q_->resample_noise(), q_target_->resample_noise();
    const BatchTensors b = sample_batch();
    const torch::Tensor td_target = td_targets(b);
    const Loss loss = forward_loss(b, td_target);
    const UpdateStats stats = loss.stats;
    if (!std::isfinite(stats.loss) || !std::isfinite(stats.q_mean)) {
      if (agent_.skip_nonfinite_updates) {
        ++counters_.skipped_updates;
        return stats;
      }
      plugin_fault(
          fmt::format("non-finite TD loss ({}) or Q-value ({}) in update {}; the run stopped, its last "
                      "checkpoint kept (agent.skip_nonfinite_updates = true skips such updates instead)",
                      stats.loss, stats.q_mean, counters_.update));
    }
    backward(loss.loss);
    optimize();
    if (uses_priorities_) {
      auto td_error = (loss.predicted - td_target).abs().contiguous();
      call(Kind::replay, plan_.replay, "update_priorities()", [&] {
        replay_->update_priorities(batch_.indices, {td_error.data_ptr<float>(), static_cast<std::size_t>(batch_.size)});
      });
    }
    return stats;
  }

  BatchTensors sample_batch() {
    const auto timed = profile_.time(Profile::replay);
    call(Kind::replay, plan_.replay, "sample()", [&] { replay_->sample(agent_.batch_size, streams_.replay, batch_); });
    require(batch_violation(batch_, {agent_.batch_size, obs_size_, n_actions_, uses_priorities_}),
            site(Kind::replay, plan_.replay, "sample()"));
    const auto B = batch_.size;
    return {as_tensor(batch_.observations, B),
            as_tensor(batch_.next_observations, B),
            torch::from_blob(batch_.actions.data(), {B, 1}, torch::kInt64),
            as_tensor(batch_.rewards, B).view({B}),
            as_tensor(batch_.discounts, B).view({B}),
            as_tensor(batch_.weights, B).view({B})};
  }

  // A forward pass of a training batch, its shape held to [B, n_actions] (a network may get it
  // right for the two rows checked when it was built and wrong for a batch).
  torch::Tensor forward(QNetwork& network, const torch::Tensor& observations) {
    auto out = network.forward(observations);
    require(output_violation(out.sizes(), observations.size(0), n_actions_),
            site(Kind::network, plan_.network, "forward()"));
    return out;
  }

  // y = r + discount * Q_target(s', a*), without autograd: no backward pass reads it.
  torch::Tensor td_targets(const BatchTensors& b) {
    const auto timed = profile_.time(Profile::target_forward);
    c10::InferenceMode no_grad;
    auto next_q_target = forward(*q_target_, b.next_observations);
    torch::Tensor next_q;
    if (agent_.double_q) {
      q_->train(!agent_.eval_mode);
      auto best = forward(*q_, b.next_observations).argmax(1, /*keepdim=*/true);
      next_q = next_q_target.gather(1, best).squeeze(1);
    } else {
      next_q = std::get<0>(next_q_target.max(1));
    }
    return b.rewards + b.discounts * next_q;
  }

  // The online network on the batch: the loss (with its graph), Q(s_i, a_i) and the row of updates.csv.
  Loss forward_loss(const BatchTensors& b, const torch::Tensor& td_target) {
    const auto timed = profile_.time(Profile::forward);
    q_->train();
    const auto q_all = forward(*q_, b.observations);
    auto predicted = q_all.detach().gather(1, b.actions).squeeze(1);
    auto loss = td_loss(q_all, predicted, b.actions, td_target, b.weights, agent_.huber());
    const UpdateStats stats{loss.item<float>(), predicted.mean().item<float>()};
    return {std::move(loss), std::move(predicted), stats};
  }

  void backward(const torch::Tensor& loss) {
    const auto timed = profile_.time(Profile::backward);
    optimizer_->zero_grad();
    loss.backward();
  }

  void optimize() {
    const auto timed = profile_.time(Profile::optimizer);
    optimizer_->clip_grad_norm(agent_.max_grad_norm);
    optimizer_->step();
  }

  bool evaluation_due() const { return experiment_.eval_freq > 0 && counters_.t % experiment_.eval_freq == 0; }

  // Greedy episodes of the online network (SB3's EvalCallback) on an environment of its own, each
  // evaluation's first reset seeded from a stream of its own: in eval mode and without parameter
  // noise the network draws nothing, so training goes on exactly as without the evaluation.
  void evaluate(Records& records) {
    const auto timed = profile_.time(Profile::evaluation);
    Counters& c = counters_;
    if (!eval_env_) eval_env_ = make_environment(plan_);
    const auto episodes = evaluate_greedy(*q_, *eval_env_, eval_plugins(),
                                          {.episodes = experiment_.eval_freq_episodes,
                                           .seed = training_eval_seed(plan_.seed(), c.evaluations),
                                           .max_episode_steps = max_steps_,
                                           .fast_act = agent_.fast_act});
    double mean = 0, square = 0, length = 0;
    for (const auto& e : episodes)
      mean += e.episode_return, square += e.episode_return * e.episode_return, length += e.length;
    const double n = static_cast<double>(episodes.size());
    mean /= n;
    length /= n;
    const double std = std::sqrt(std::max(0.0, square / n - mean * mean));
    records.evals->add({c.evaluations, c.t, mean, std, length});
    records.tensorboard.scalar("eval/mean_return", c.t, static_cast<float>(mean));
    records.flush();
    ++c.evaluations;
    if (mean > c.best_eval) {
      c.best_eval = mean;
      c.best_eval_step = c.t;
      if (agent_.best_by_eval()) c.best_model_sha256 = save_model(*q_, files_.model("best"));
    }
  }

  // Every `target_update_interval` steps once `learning_starts` steps are taken.
  void update_target() {
    const Counters& c = counters_;
    if (c.t < agent_.learning_starts || c.t % agent_.target_update_interval != 0) return;
    const auto timed = profile_.time(Profile::optimizer);
    update_target(agent_.tau);
  }

  // target <- tau * online + (1 - tau) * target; buffers are copied.
  void update_target(double tau) {
    torch::NoGradGuard no_grad;
    auto online = q_->parameters(), target = q_target_->parameters();
    for (std::size_t i = 0; i < online.size(); ++i) {
      if (tau == 1.0) target[i].copy_(online[i]);
      else target[i].mul_(1.0 - tau).add_(online[i], tau);
    }
    auto online_buffers = q_->buffers(), target_buffers = q_target_->buffers();
    for (std::size_t i = 0; i < online_buffers.size(); ++i) target_buffers[i].copy_(online_buffers[i]);
  }

  TrainingState state() {
    return {plan_, *q_, *q_target_, *optimizer_, streams_.explore, streams_.replay, *replay_, counters_};
  }

  double segment_seconds() const { return std::chrono::duration<double>(Clock::now() - segment_start_).count(); }

  bool checkpoint_due() const {
    const auto interval = experiment_.checkpoint_interval;
    return interval > 0 && counters_.t % interval == 0 && counters_.t < experiment_.total_timesteps;
  }

  // The records flushed, then everything to resume from here; the time it takes is not training's.
  void checkpoint(Records& records) {
    const auto timed = profile_.time(Profile::checkpoints);
    Counters& c = counters_;
    records.flush();
    c.episodes_csv_size = records.episodes.size();
    c.updates_csv_size = records.updates.size();
    c.evals_csv_size = records.evals ? records.evals->size() : 0;
    c.tensorboard_size = records.tensorboard.flushed_size();
    c.train_seconds += segment_seconds();
    write_checkpoint(files_.checkpoint(), checkpoint_identity(plan_, max_steps_), state());
    c.train_seconds -= segment_seconds();
  }

  // A requested stop: a checkpoint at the end of this step, then Interrupted.
  [[noreturn]] void stop(int signal, Records& records, Progress& progress) {
    checkpoint(records);
    progress.finish();
    throw Interrupted(signal, fmt::format("stopped by signal {} at step {}: checkpoint written; continue with "
                                          "engine run --resume {}",
                                          signal, counters_.t, files_.dir().string()));
  }

  // The progress line's "return -123.4  epsilon 0.050": the mean of the last 20 episodes' returns.
  std::string progress_detail(double explore_value) const {
    const double mean = mean_recent_return();
    return fmt::format("return {}  {} {:.3f}", std::isnan(mean) ? "-" : fmt::format("{:.1f}", mean), value_name_,
                       explore_value);
  }

  double mean_recent_return() const {
    const auto& r = counters_.recent;
    return r.empty() ? std::nan("") : std::accumulate(r.begin(), r.end(), 0.0) / r.size();
  }

  // The final model, its greedy evaluation, the summary; the spent checkpoint goes.
  void finish(Records& records, Progress& progress) {
    Counters& c = counters_;
    records.flush();
    records.tensorboard.close();
    progress.finish();
    c.train_seconds += segment_seconds();
    const std::string final_sha256 = save_model(*q_, files_.model("final"));
    const auto eval_env = make_environment(plan_);
    const auto eval = evaluate_greedy(*q_, *eval_env, eval_plugins(),
                                      {.episodes = experiment_.eval_episodes,
                                       .seed = streams_.eval_env_seed,
                                       .max_episode_steps = max_steps_,
                                       .fast_act = agent_.fast_act});
    write_eval_csv(files_.final_eval(), eval);
    write_summary(files_.summary(), {plan_, env_.spec(), c, parameter_count(*q_), eval, streams_.eval_env_seed,
                                     threads_, profile_, final_sha256});
    std::error_code ec;
    fs::remove(files_.checkpoint(), ec);  // a finished run has its summary; the checkpoint is spent
    fmt::print(stderr, "{} seed {}: {} episodes, last return {}, best {}, eval mean {} ({:.0f} steps/s) -> {}\n",
               plan_.name(), plan_.seed(), c.episode, number(c.last_return), number(c.best_return),
               eval.empty() ? "-" : number(eval_mean(eval)), experiment_.total_timesteps / c.train_seconds,
               files_.dir().string());
  }

  Plan plan_;
  RunFiles files_{{}};  // the run directory being written
  int threads_;
  AgentConfig agent_;
  ExperimentConfig experiment_;
  Streams streams_;
  CheckedEnvironment env_;                 // its spec: the run's
  std::unique_ptr<Environment> eval_env_;  // for evaluations during training
  std::int64_t obs_size_, n_actions_, max_steps_;
  ActingQValues acting_;
  std::shared_ptr<QNetwork> q_, q_target_;
  std::unique_ptr<Adam> optimizer_;
  std::unique_ptr<ReplayBuffer> replay_;
  std::unique_ptr<Explorer> explorer_;
  std::string value_name_;  // what the explorer's schedule is called: "epsilon"
  bool uses_priorities_ = false;
  Batch batch_;
  Counters counters_;
  Profile profile_;
  Clock::time_point segment_start_;
  std::int64_t step_ = 0;  // the environment step being taken (counters_.t + 1), 0 before the first
};

Trainer::Trainer(Plan plan, int threads) : impl_(std::make_unique<Impl>(std::move(plan), threads)) {}
Trainer::~Trainer() = default;
std::int64_t Trainer::max_episode_steps() const { return impl_->max_episode_steps(); }
void Trainer::run(const fs::path& run_dir, bool resume) { impl_->run(run_dir, resume); }

}  // namespace rle::engine
