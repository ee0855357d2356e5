#include "trainer.hpp"

#include <dlfcn.h>
#include <unistd.h>
#include <xmmintrin.h>

#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <numeric>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "model_io.hpp"
#include "output.hpp"
#include "progress.hpp"
#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/network.hpp"
#include "rle/replay.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

// Denormal floats make Adam about 5x slower on these networks. Flushed only around network
// work: the environments' physics keeps IEEE semantics, as in Gymnasium.
class FlushDenormals {
 public:
  FlushDenormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | 0x8040); }  // FTZ | DAZ
  ~FlushDenormals() { _mm_setcsr(saved_); }

 private:
  unsigned saved_;
};

// The engine's random streams, all derived from the one experiment seed. The environment takes
// the seed itself at its first reset, exactly as Gymnasium's reset(seed=seed).
struct Streams {
  explicit Streams(std::uint64_t seed)
      : explore(SeedSequence(seed, {1})),
        replay(SeedSequence(seed, {2})),
        network_init(SeedSequence(seed, {3}).generate_state64(1)[0]),
        eval_env_seed(SeedSequence(seed, {4}).generate_state32(1)[0]) {}
  Generator explore, replay;
  std::uint64_t network_init, eval_env_seed;
};

struct Hyperparameters {
  explicit Hyperparameters(const ConfigView& a)
      : learning_rate(a.get_double("learning_rate")),
        adam_eps(a.get_double("adam_eps")),
        batch_size(a.get_int("batch_size")),
        gamma(a.get_double("gamma")),
        tau(a.get_double("tau")),
        train_freq(a.get_int("train_freq")),
        gradient_steps(a.get_int("gradient_steps")),
        learning_starts(a.get_int("learning_starts")),
        target_update_interval(a.get_int("target_update_interval")),
        max_grad_norm(a.get_double("max_grad_norm")),
        huber(a.get_string("loss") == "huber"),
        double_q(a.get_bool("double_q")),
        bootstrap_on_truncation(a.get_bool("bootstrap_on_truncation")),
        eval_mode(a.get_bool("eval_mode")) {}
  double learning_rate, adam_eps;
  std::int64_t batch_size;
  double gamma, tau;
  std::int64_t train_freq, gradient_steps, learning_starts, target_update_interval;
  double max_grad_norm;
  bool huber, double_q, bootstrap_on_truncation, eval_mode;
};

torch::Tensor as_tensor(std::span<const float> values, std::int64_t rows) {
  return torch::from_blob(const_cast<float*>(values.data()), {rows, static_cast<std::int64_t>(values.size()) / rows},
                          torch::kFloat32);
}

std::string number(double x) { return fmt::format("{}", x); }

}  // namespace

void configure_torch(int threads) {
  torch::set_num_threads(threads);
  // Debian's LibTorch calls the system BLAS; OpenBLAS keeps its own thread pool.
  using SetThreads = void (*)(int);
  if (auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(threads);
}

struct Trainer::Impl {
  Impl(Plan p, int threads_)
      : plan(std::move(p)),
        threads(threads_),
        hp(plan.agent),
        streams(plan.seed()),
        env(factory<EnvironmentFactory>(*plan.env.component).make(plan.env.config)),
        spec(env->spec()) {
    obs_size = spec.observation.size();
    n_actions = spec.action.n;
    if (obs_size <= 0 || n_actions <= 0)
      throw Error("environment plugin '" + plan.env.component->name + "' has an empty observation or action space");
    const auto limit = plan.env_engine.get_int("max_episode_steps");
    max_steps = limit > 0 ? limit : spec.max_episode_steps;
    if (max_steps <= 0) throw Error("env.max_episode_steps: the environment has no default time limit; set one");
    total_timesteps = plan.experiment.get_int("total_timesteps");

    torch::manual_seed(streams.network_init);
    q = make_network(plan, spec);
    q_target = make_network(plan, spec);
    target_update(1.0);
    q_target->train(!hp.eval_mode);
    optimizer = std::make_unique<torch::optim::Adam>(
        q->parameters(), torch::optim::AdamOptions(hp.learning_rate).eps(hp.adam_eps));

    replay = factory<ReplayFactory>(*plan.replay.component).make(plan.replay.config, ReplayContext{obs_size, hp.gamma});
    explorer = factory<ExplorerFactory>(*plan.explorer.component)
                   .make(plan.explorer.config, ExplorerContext{total_timesteps, n_actions});
  }

  // Q(s, .) of the online network for one observation, for acting.
  std::span<const float> q_values(std::span<const float> obs, bool greedy_eval = false) {
    c10::InferenceMode inference;
    FlushDenormals ftz;
    q->train(!(hp.eval_mode || greedy_eval));
    acting_q = q->forward(as_tensor(obs, 1)).contiguous();
    return {acting_q.data_ptr<float>(), static_cast<std::size_t>(n_actions)};
  }

  // target <- tau * online + (1 - tau) * target; buffers are copied.
  void target_update(double tau) {
    torch::NoGradGuard no_grad;
    auto online = q->parameters(), target = q_target->parameters();
    for (std::size_t i = 0; i < online.size(); ++i) {
      if (tau == 1.0) target[i].copy_(online[i]);
      else target[i].mul_(1.0 - tau).add_(online[i], tau);
    }
    auto online_buffers = q->buffers(), target_buffers = q_target->buffers();
    for (std::size_t i = 0; i < online_buffers.size(); ++i) target_buffers[i].copy_(online_buffers[i]);
  }

  struct UpdateStats {
    float loss, q_mean;
  };

  // One gradient step on a sampled batch: y = r + discount * Q_target(s', a*), with
  // a* = argmax_a Q_online(s', a) (double DQN) or argmax_a Q_target(s', a).
  UpdateStats gradient_step() {
    FlushDenormals ftz;
    replay->sample(hp.batch_size, streams.replay, batch);
    const auto B = batch.size;
    auto observations = as_tensor(batch.observations, B), next_observations = as_tensor(batch.next_observations, B);
    auto actions = torch::from_blob(batch.actions.data(), {B, 1}, torch::kInt64);
    auto rewards = as_tensor(batch.rewards, B).view({B}), discounts = as_tensor(batch.discounts, B).view({B});
    auto weights = as_tensor(batch.weights, B).view({B});

    torch::Tensor td_target;
    {
      torch::NoGradGuard no_grad;
      auto next_q_target = q_target->forward(next_observations);
      torch::Tensor next_q;
      if (hp.double_q) {
        q->train(!hp.eval_mode);
        auto best = q->forward(next_observations).argmax(1, /*keepdim=*/true);
        next_q = next_q_target.gather(1, best).squeeze(1);
      } else {
        next_q = std::get<0>(next_q_target.max(1));
      }
      td_target = rewards + discounts * next_q;
    }
    q->train();
    auto predicted = q->forward(observations).gather(1, actions).squeeze(1);
    auto elementwise = hp.huber ? torch::smooth_l1_loss(predicted, td_target, torch::Reduction::None)
                                : (predicted - td_target).pow(2);
    auto loss = (weights * elementwise).mean();
    optimizer->zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(q->parameters(), hp.max_grad_norm);
    optimizer->step();
    if (replay->uses_priorities()) {
      auto td_error = (predicted.detach() - td_target).abs().contiguous();
      replay->update_priorities(batch.indices, {td_error.data_ptr<float>(), static_cast<std::size_t>(B)});
    }
    return {loss.item<float>(), predicted.detach().mean().item<float>()};
  }

  // Greedy episodes of the online network on a fresh environment with its own seed.
  std::vector<std::pair<double, std::int64_t>> evaluate(std::int64_t episodes) {
    std::vector<std::pair<double, std::int64_t>> results;
    if (episodes == 0) return results;
    auto eval_env = factory<EnvironmentFactory>(*plan.env.component).make(plan.env.config);
    std::vector<float> obs;
    for (std::int64_t e = 0; e < episodes; ++e) {
      auto first = eval_env->reset(e == 0 ? std::optional<std::uint64_t>(streams.eval_env_seed) : std::nullopt);
      obs.assign(first.begin(), first.end());
      double ret = 0;
      std::int64_t length = 0;
      while (true) {
        auto qv = q_values(obs, /*greedy_eval=*/true);
        const auto action = std::max_element(qv.begin(), qv.end()) - qv.begin();
        const Step s = eval_env->step(action);
        ret += s.reward, ++length;
        obs.assign(s.observation.begin(), s.observation.end());
        if (s.terminated || length >= max_steps) break;
      }
      results.emplace_back(ret, length);
    }
    return results;
  }

  void write_provenance(JsonWriter& json) {
    json.begin_object("versions")
        .field("rle", RLE_SDK_VERSION)
        .field("abi", std::int64_t{RLE_ABI_VERSION})
        .field("torch", TORCH_VERSION)
        .field("fingerprint", RLE_BUILD_FINGERPRINT)
        .end_object();
    json.begin_object("plugins");
    const std::pair<const char*, const Role*> roles[] = {
        {"env", &plan.env}, {"network", &plan.network}, {"replay", &plan.replay}, {"explorer", &plan.explorer}};
    for (const auto& [name, role] : roles) {
      const Component& c = *role->component;
      json.begin_object(name)
          .field("name", c.name)
          .field("version", c.version)
          .field("plugin", c.plugin)
          .field("plugin_version", c.plugin_version)
          .field("file", fs::absolute(c.file).lexically_normal().string())
          .field("sha256", sha256_file(c.file))
          .end_object();
    }
    json.end_object();
  }

  Plan plan;
  int threads;
  Hyperparameters hp;
  Streams streams;
  std::unique_ptr<Environment> env;
  EnvSpec spec;
  std::int64_t obs_size = 0, n_actions = 0, max_steps = 0, total_timesteps = 0;
  std::shared_ptr<QNetwork> q, q_target;
  std::unique_ptr<torch::optim::Adam> optimizer;
  std::unique_ptr<ReplayBuffer> replay;
  std::unique_ptr<Explorer> explorer;
  Batch batch;
  torch::Tensor acting_q;
};

Trainer::Trainer(Plan plan, int threads) : impl_(std::make_unique<Impl>(std::move(plan), threads)) {}
Trainer::~Trainer() = default;
std::int64_t Trainer::max_episode_steps() const { return impl_->max_steps; }

void Trainer::run(const fs::path& run_dir) {
  Impl& m = *impl_;
  const auto& hp = m.hp;
  const auto started = std::chrono::system_clock::now();
  const auto clock_start = std::chrono::steady_clock::now();
  write_file_atomic(run_dir / "config.toml", m.plan.to_toml(m.max_steps));

  CsvFile episodes(run_dir / "episodes.csv", "episode,step,return,length,terminated,truncated");
  const std::string value_name(m.explorer->value_name());
  CsvFile updates(run_dir / "updates.csv", "update,step,loss,q_mean," + value_name);
  Progress progress(m.plan.name() + " seed " + std::to_string(m.plan.seed()), m.total_timesteps,
                    m.plan.experiment.get_double("progress_interval"));

  auto first = m.env->reset(m.plan.seed());
  std::vector<float> obs(first.begin(), first.end());
  double episode_return = 0, best_return = -std::numeric_limits<double>::infinity(), return_sum = 0;
  std::int64_t episode_length = 0, episode = 0, update = 0, best_episode = -1, best_step = 0;
  std::deque<double> recent;  // the last 20 returns, for the progress line
  double last_return = std::nan("");

  for (std::int64_t t = 0; t < m.total_timesteps;) {
    const double explore_value = m.explorer->value(t);
    const QValues q_of_obs = [&] { return m.q_values(obs); };
    const std::int64_t action = m.explorer->act(q_of_obs, t, m.streams.explore);
    const Step s = m.env->step(action);
    ++t, ++episode_length, episode_return += s.reward;
    const bool truncated = episode_length >= m.max_steps;
    m.replay->add({obs, action, s.reward, s.observation, s.terminated || (truncated && !hp.bootstrap_on_truncation),
                   truncated});
    obs.assign(s.observation.begin(), s.observation.end());

    if (s.terminated || truncated) {
      episodes.row(fmt::format("{},{},{},{},{:d},{:d}", episode, t, number(episode_return), episode_length,
                               s.terminated, truncated));
      episodes.flush();
      if (episode_return > best_return) {  // the paper saves the best training episode's model
        best_return = episode_return, best_episode = episode, best_step = t;
        save_model(*m.q, run_dir / "model_best.pt");
      }
      return_sum += episode_return, last_return = episode_return;
      recent.push_back(episode_return);
      if (recent.size() > 20) recent.pop_front();
      ++episode, episode_return = 0, episode_length = 0;
      auto reset = m.env->reset(std::nullopt);
      obs.assign(reset.begin(), reset.end());
    }

    // `t` counts the environment steps taken, as SB3's num_timesteps.
    if (t >= hp.learning_starts && t % hp.train_freq == 0) {
      const std::int64_t n = hp.gradient_steps < 0 ? hp.train_freq : hp.gradient_steps;
      for (std::int64_t g = 0; g < n; ++g) {
        const auto stats = m.gradient_step();
        updates.row(fmt::format("{},{},{},{},{}", update++, t, number(stats.loss), number(stats.q_mean),
                                number(explore_value)));
      }
    }
    if (t >= hp.learning_starts && t % hp.target_update_interval == 0) m.target_update(hp.tau);

    const double mean_recent =
        recent.empty() ? std::nan("") : std::accumulate(recent.begin(), recent.end(), 0.0) / recent.size();
    progress.update(t, mean_recent, explore_value, value_name);
  }
  updates.flush();
  progress.finish();
  const double train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_start).count();

  save_model(*m.q, run_dir / "model_final.pt");
  const auto eval = m.evaluate(m.plan.experiment.get_int("eval_episodes"));
  {
    CsvFile eval_csv(run_dir / "eval.csv", "episode,return,length");
    for (std::size_t i = 0; i < eval.size(); ++i)
      eval_csv.row(fmt::format("{},{},{}", i, number(eval[i].first), eval[i].second));
    eval_csv.flush();
  }

  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  JsonWriter json;
  json.begin_object()
      .field("experiment", m.plan.name())
      .field("config", fs::absolute(m.plan.config_file).lexically_normal().string())
      .field("seed", static_cast<std::int64_t>(m.plan.seed()))
      .field("env", m.spec.id)
      .field("total_timesteps", m.total_timesteps)
      .field("episodes", episode)
      .field("updates", update)
      .field("parameter_count", parameter_count(*m.q))
      .field("wall_time_s", train_seconds)
      .field("steps_per_second", m.total_timesteps / train_seconds)
      .field("threads", std::int64_t{m.threads})
      .field("host", std::string(host))
      .field("started_at", fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(started))));
  json.begin_object("returns")
      .field("mean", episode ? return_sum / episode : std::nan(""))
      .field("last", last_return)
      .field("best", best_return)
      .field("reward_threshold", m.spec.reward_threshold.value_or(std::nan("")))
      .end_object();
  json.begin_object("best_model")
      .field("file", "model_best.pt")
      .field("episode", best_episode)
      .field("step", best_step)
      .field("return", best_return)
      .end_object();
  double eval_sum = 0;
  for (const auto& e : eval) eval_sum += e.first;
  json.begin_object("eval")
      .field("model", "model_final.pt")
      .field("episodes", static_cast<std::int64_t>(eval.size()))
      .field("seed", static_cast<std::int64_t>(m.streams.eval_env_seed))
      .field("mean_return", eval.empty() ? std::nan("") : eval_sum / eval.size())
      .end_object();
  m.write_provenance(json);
  json.end_object();
  write_file_atomic(run_dir / "summary.json", json.str());
  fmt::print(stderr, "{} seed {}: {} episodes, last return {}, best {}, eval mean {} ({:.0f} steps/s) -> {}\n",
             m.plan.name(), m.plan.seed(), episode, number(last_return), number(best_return),
             eval.empty() ? "-" : number(eval_sum / eval.size()), m.total_timesteps / train_seconds,
             run_dir.string());
}

}  // namespace rle::engine
