#include "trainer.hpp"

#include <dlfcn.h>
#include <malloc.h>
#include <unistd.h>

#include <torch/torch.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <deque>
#include <numeric>
#include <fstream>
#include <sstream>

#include <fmt/chrono.h>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include "adam.hpp"
#include "blas.hpp"
#include "block_cache.hpp"
#include "evaluate.hpp"
#include "faults.hpp"
#include "model_io.hpp"
#include "output.hpp"
#include "progress.hpp"
#include "rle/bytes.hpp"
#include "td_loss.hpp"
#include "tensorboard.hpp"
#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/network.hpp"
#include "rle/replay.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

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
        eval_mode(a.get_bool("eval_mode")),
        skip_nonfinite_updates(a.get_bool("skip_nonfinite_updates")),
        fast_act(a.get_bool("fast_act")) {}
  double learning_rate, adam_eps;
  std::int64_t batch_size;
  double gamma, tau;
  std::int64_t train_freq, gradient_steps, learning_starts, target_update_interval;
  double max_grad_norm;
  bool huber, double_q, bootstrap_on_truncation, eval_mode, skip_nonfinite_updates, fast_act;
};

std::atomic<int> g_stop_signal{0};

constexpr std::string_view kCheckpointMagic = "rle checkpoint 3\n";

// Wall time of the training loop by phase, lap by lap: each lap() charges the time since the
// previous one to its phase. Reported in summary.json (the last segment's, if resumed).
class Profile {
 public:
  enum Phase { acting, environment, replay, target_forward, forward, backward, optimizer, records, checkpoints, kPhases };
  static constexpr std::array<const char*, kPhases> kNames = {
      "acting", "environment", "replay", "target_forward", "forward_loss", "backward", "optimizer", "records", "checkpoints"};

  void lap(Phase phase) {
    const auto now = Clock::now();
    seconds_[phase] += std::chrono::duration<double>(now - mark_).count();
    mark_ = now;
  }
  double seconds(int phase) const { return seconds_[static_cast<std::size_t>(phase)]; }

 private:
  using Clock = std::chrono::steady_clock;
  std::array<double, kPhases> seconds_{};
  Clock::time_point mark_ = Clock::now();
};

// Where the training loop stands: everything besides the components' own state that a resumed
// run needs to go on exactly as the uninterrupted one.
struct Counters {
  std::int64_t t = 0;  // environment steps taken
  std::int64_t episode = 0, update = 0, skipped_updates = 0, episode_length = 0;
  double episode_return = 0, return_sum = 0;
  double best_return = -std::numeric_limits<double>::infinity(), last_return = std::nan("");
  std::int64_t best_episode = -1, best_step = 0;
  std::vector<double> recent;        // the last 20 returns, for the progress line
  std::vector<float> obs;            // the current observation
  std::vector<std::int32_t> actions;  // every action so far: replaying them restores the environment
  std::int64_t episodes_csv_size = 0, updates_csv_size = 0, tensorboard_size = 0;
  std::string tensorboard_file;  // the run's one event file, under tensorboard/
  double train_seconds = 0;  // over every segment of a resumed run
  std::int64_t segments = 1;

  void save(ByteWriter& out) const {
    for (auto v : {t, episode, update, skipped_updates, episode_length, best_episode, best_step, episodes_csv_size,
                   updates_csv_size, tensorboard_size, segments})
      out.put(v);
    out.put_string(tensorboard_file);
    for (auto v : {episode_return, return_sum, best_return, last_return, train_seconds}) out.put(v);
    out.put_vector(recent), out.put_vector(obs), out.put_vector(actions);
  }
  void load(ByteReader& in) {
    for (auto* v : {&t, &episode, &update, &skipped_updates, &episode_length, &best_episode, &best_step,
                    &episodes_csv_size, &updates_csv_size, &tensorboard_size, &segments})
      *v = in.get<std::int64_t>();
    tensorboard_file = in.get_string();
    for (auto* v : {&episode_return, &return_sum, &best_return, &last_return, &train_seconds}) *v = in.get<double>();
    recent = in.get_vector<double>(), obs = in.get_vector<float>(), actions = in.get_vector<std::int32_t>();
  }
};

template <class Archive>
std::string archive_bytes(const std::function<void(Archive&)>& fill) {
  Archive archive;
  fill(archive);
  std::ostringstream bytes;
  archive.save_to(bytes);
  return bytes.str();
}

void load_archive(const std::string& bytes, const std::function<void(torch::serialize::InputArchive&)>& use) {
  std::istringstream in(bytes);
  torch::serialize::InputArchive archive;
  archive.load_from(in);
  use(archive);
}

torch::Tensor as_tensor(std::span<const float> values, std::int64_t rows) {
  return torch::from_blob(const_cast<float*>(values.data()), {rows, static_cast<std::int64_t>(values.size()) / rows},
                          torch::kFloat32);
}

std::string number(double x) { return fmt::format("{}", x); }

}  // namespace

void request_stop(int signal) noexcept { g_stop_signal.store(signal); }
int stop_requested() noexcept { return g_stop_signal.load(); }

void configure_torch(int threads) {
  // Tensors of a few hundred KiB (attention weights, batches) would each be a fresh mmap and a
  // round of page faults; keeping freed memory in the heap makes them reuse it.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  install_block_cache();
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
        env(build_environment()),
        spec(env->spec()) {
    obs_size = spec.observation.size();
    n_actions = spec.action.n;
    acting_values.resize(static_cast<std::size_t>(std::max<std::int64_t>(n_actions, 0)));
    if (obs_size <= 0 || n_actions <= 0)
      throw Error("environment plugin '" + plan.env.component->name + "' has an empty observation or action space");
    const auto limit = plan.env_engine.get_int("max_episode_steps");
    max_steps = limit > 0 ? limit : spec.max_episode_steps;
    if (max_steps <= 0) throw Error("env.max_episode_steps: the environment has no default time limit; set one");
    total_timesteps = plan.experiment.get_int("total_timesteps");
    checkpoint_interval = plan.experiment.get_int("checkpoint_interval");

    torch::manual_seed(streams.network_init);
    q = built("network", plan.network, [&] { return make_network(plan, spec); });
    q_target = built("network", plan.network, [&] { return make_network(plan, spec); });
    check_network_output();
    target_update(1.0);
    q_target->train(!hp.eval_mode);
    optimizer = std::make_unique<Adam>(q->parameters(), hp.learning_rate, hp.adam_eps);
    replay = built("replay", plan.replay, [&] {
      return factory<ReplayFactory>(*plan.replay.component).make(plan.replay.config, ReplayContext{obs_size, hp.gamma, total_timesteps});
    });
    explorer = built("explorer", plan.explorer, [&] {
      return factory<ExplorerFactory>(*plan.explorer.component)
          .make(plan.explorer.config, ExplorerContext{total_timesteps, n_actions});
    });
  }

  // A component's factory call; whatever it throws is reported as that plugin's failure.
  template <class Make>
  auto built(const char* kind, const Role& role, Make make) -> decltype(make()) {
    try {
      return make();
    } catch (const ConfigError&) {
      throw;  // located by the caller at the offending value
    } catch (const std::exception& e) {
      throw Error(std::string(kind) + " plugin '" + role.component->name + "' failed to build: " + e.what());
    }
  }

  std::unique_ptr<Environment> build_environment() {
    return built("environment", plan.env, [&] { return factory<EnvironmentFactory>(*plan.env.component).make(plan.env.config); });
  }

  // A network that does not map [B, obs] to [B, n_actions] is refused before training.
  void check_network_output() {
    torch::NoGradGuard no_grad;
    const auto out = q->forward(torch::zeros({2, obs_size}));
    if (out.dim() != 2 || out.size(0) != 2 || out.size(1) != n_actions)
      throw Error("network plugin '" + plan.network.component->name + "' maps [2, " + std::to_string(obs_size) +
                  "] observations to " + fmt::format("[{}]", fmt::join(out.sizes(), ", ")) + ", expected [2, " + std::to_string(n_actions) + "]");
  }

  // `during_step`: the fault happened while taking step t + 1 (t counts the steps already taken).
  [[noreturn]] void plugin_fault(const std::string& what, bool during_step = true) const {
    throw RunError(fmt::format("step {}: {}", counters.t + (during_step ? 1 : 0), what));
  }

  // An environment step, held to the environment's contract.
  Step checked_step(Environment& e, std::int64_t action) {
    const Step s = e.step(action);
    check_observation(s.observation, "step()");
    if (!std::isfinite(s.reward))
      plugin_fault(fmt::format("environment plugin '{}' returned a non-finite reward ({})", plan.env.component->name, s.reward));
    return s;
  }

  void check_observation(std::span<const float> obs, const char* call) const {
    if (static_cast<std::int64_t>(obs.size()) != obs_size)
      plugin_fault(fmt::format("environment plugin '{}' {} returned {} observation values, its spec says {}",
                               plan.env.component->name, call, obs.size(), obs_size));
    for (float x : obs)
      if (!std::isfinite(x))
        plugin_fault(fmt::format("environment plugin '{}' {} returned a non-finite observation", plan.env.component->name, call));
  }

  // Q(s, .) of the online network for one observation, for acting.
  std::span<const float> q_values(std::span<const float> obs) {
    c10::InferenceMode inference;
    FlushDenormals ftz;
    q->train(!hp.eval_mode);
    std::span<const float> values;
    if (hp.fast_act && q->act(obs, acting_values)) {
      values = acting_values;
    } else {
      acting_q = q->forward(as_tensor(obs, 1)).contiguous();
      if (acting_q.numel() != n_actions)
        plugin_fault(fmt::format("network plugin '{}' returned {} Q-values for one observation, expected {}",
                                 plan.network.component->name, acting_q.numel(), n_actions));
      values = {acting_q.data_ptr<float>(), static_cast<std::size_t>(n_actions)};
    }
    for (float v : values)
      if (!std::isfinite(v)) plugin_fault("non-finite Q-value while acting");
    return values;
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
    profile.lap(Profile::replay);

    torch::Tensor td_target;
    {
      c10::InferenceMode no_grad;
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
    profile.lap(Profile::target_forward);
    q->train();
    const auto q_all = q->forward(observations);
    const auto predicted = q_all.detach().gather(1, actions).squeeze(1);
    const auto loss = td_loss(q_all, predicted, actions, td_target, weights, hp.huber);
    const UpdateStats stats{loss.item<float>(), predicted.mean().item<float>()};
    profile.lap(Profile::forward);
    if (!std::isfinite(stats.loss) || !std::isfinite(stats.q_mean)) {
      if (hp.skip_nonfinite_updates) {
        ++counters.skipped_updates;
        return stats;
      }
      plugin_fault(fmt::format("non-finite TD loss ({}) or Q-value ({}) in update {}; the run stopped, its last "
                               "checkpoint kept (agent.skip_nonfinite_updates = true skips such updates instead)",
                               stats.loss, stats.q_mean, counters.update), /*during_step=*/false);
    }
    optimizer->zero_grad();
    loss.backward();
    profile.lap(Profile::backward);
    optimizer->clip_grad_norm(hp.max_grad_norm);
    optimizer->step();
    profile.lap(Profile::optimizer);
    if (replay->uses_priorities()) {
      auto td_error = (predicted - td_target).abs().contiguous();
      replay->update_priorities(batch.indices, {td_error.data_ptr<float>(), static_cast<std::size_t>(B)});
    }
    return stats;
  }

  void write_provenance(JsonWriter& json) {
    json.begin_object("versions")
        .field("rle", RLE_SDK_VERSION)
        .field("abi", std::int64_t{RLE_ABI_VERSION})
        .field("torch", TORCH_VERSION)
        .field("fingerprint", RLE_BUILD_FINGERPRINT)
        .field("blas", blas_description())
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

  // What a checkpoint must agree with to be resumed: the resolved config, plugins, engine build.
  std::string identity() const {
    const std::string config = plan.to_toml(max_steps);
    const std::string body = config.substr(config.find('\n') + 1);  // without the "resolved from FILE" line
    std::string id = "rle " RLE_SDK_VERSION "; " RLE_BUILD_FINGERPRINT "; config sha256 " + sha256_hex(body);
    for (const Role* role : {&plan.env, &plan.network, &plan.replay, &plan.explorer})
      id += "; " + role->component->name + " " + role->component->version + " (plugin " + role->component->plugin +
            " " + role->component->plugin_version + ")";
    return id;
  }

  void write_checkpoint(const fs::path& run_dir) {
    ByteWriter out;
    out.put_string(kCheckpointMagic);
    out.put_string(identity());
    using Out = torch::serialize::OutputArchive;
    out.put_string(archive_bytes<Out>([&](Out& a) { q->save(a); }));
    out.put_string(archive_bytes<Out>([&](Out& a) { q_target->save(a); }));
    out.put_string(archive_bytes<Out>([&](Out& a) { optimizer->save(a); }));
    auto torch_rng = at::detail::getDefaultCPUGenerator().get_state();
    out.put_string(archive_bytes<Out>([&](Out& a) { a.write("state", torch_rng); }));
    for (const Generator* g : {&streams.explore, &streams.replay}) out.put(g->state());
    ByteWriter replay_state;
    replay->save(replay_state);
    out.put_string(replay_state.bytes());
    counters.save(out);
    std::string bytes = out.take();
    bytes += sha256_hex(bytes);  // a truncated or altered file fails this
    write_file_atomic(run_dir / "checkpoint.rle", bytes);
  }

  void read_checkpoint(const fs::path& run_dir) {
    const fs::path file = run_dir / "checkpoint.rle";
    std::ifstream in(file, std::ios::binary);
    if (!in) throw Error(file.string() + ": no checkpoint to resume from");
    const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    if (bytes.size() < 64 || sha256_hex(std::string_view(bytes).substr(0, bytes.size() - 64)) != bytes.substr(bytes.size() - 64))
      throw Error(file.string() + ": not an rle checkpoint, or truncated or corrupt");
    ByteReader r(std::string_view(bytes).substr(0, bytes.size() - 64), file.string());
    if (r.get_string() != kCheckpointMagic) throw Error(file.string() + ": not an rle checkpoint of this version");
    if (const auto written = r.get_string(); written != identity())
      throw Error(file.string() + ": written for another config or plugin version; checkpoint: " + written +
                  "; now: " + identity());
    try {
      load_archive(r.get_string(), [&](auto& a) { q->load(a); });
      load_archive(r.get_string(), [&](auto& a) { q_target->load(a); });
      load_archive(r.get_string(), [&](auto& a) { optimizer->load(a); });
      load_archive(r.get_string(), [&](auto& a) {
        torch::Tensor state;
        a.read("state", state);
        at::Generator generator = at::detail::getDefaultCPUGenerator();  // a handle on the global one
        generator.set_state(state);
      });
    } catch (const c10::Error& e) {
      throw Error(file.string() + ": cannot restore the networks: " + e.what_without_backtrace());
    }
    for (Generator* g : {&streams.explore, &streams.replay}) g->set_state(r.get<Pcg64::State>());
    const std::string replay_state = r.get_string();
    ByteReader replay_reader(replay_state, file.string() + " (replay)");
    replay->load(replay_reader);
    replay_reader.finish();
    counters.load(r);
    r.finish();
  }

  // Replays every action since the first reset: deterministic environments end where they were.
  void restore_environment() {
    env->reset(plan.seed());
    std::int64_t length = 0;
    std::span<const float> obs;
    for (const auto action : counters.actions) {
      const Step s = checked_step(*env, action);
      obs = s.observation;
      if (s.terminated || ++length >= max_steps) obs = env->reset(std::nullopt), length = 0;
    }
    if (length != counters.episode_length || (!counters.actions.empty() && !std::equal(obs.begin(), obs.end(), counters.obs.begin(), counters.obs.end())))
      throw RunError("environment plugin '" + plan.env.component->name +
                     "' did not replay to the checkpointed state: it is not deterministic given its seed and actions");
  }

  Plan plan;
  int threads;
  Hyperparameters hp;
  Streams streams;
  std::unique_ptr<Environment> env;
  EnvSpec spec;
  std::int64_t obs_size = 0, n_actions = 0, max_steps = 0, total_timesteps = 0, checkpoint_interval = 0;
  std::shared_ptr<QNetwork> q, q_target;
  std::unique_ptr<Adam> optimizer;
  std::unique_ptr<ReplayBuffer> replay;
  std::unique_ptr<Explorer> explorer;
  Batch batch;
  torch::Tensor acting_q;
  std::vector<float> acting_values;  // the fast path's Q-values
  Counters counters;
  Profile profile;
};

Trainer::Trainer(Plan plan, int threads) : impl_(std::make_unique<Impl>(std::move(plan), threads)) {}
Trainer::~Trainer() = default;
std::int64_t Trainer::max_episode_steps() const { return impl_->max_steps; }

void Trainer::run(const fs::path& run_dir, bool resume) {
  Impl& m = *impl_;
  const auto& hp = m.hp;
  Counters& c = m.counters;
  const auto segment_start = std::chrono::steady_clock::now();
  const std::string value_name(m.explorer->value_name());
  Profile& profile = m.profile;
  std::unique_ptr<CsvFile> episodes, updates;
  if (resume) {
    m.read_checkpoint(run_dir);
    ++c.segments;
    m.restore_environment();
    episodes = std::make_unique<CsvFile>(run_dir / "episodes.csv", c.episodes_csv_size);
    updates = std::make_unique<CsvFile>(run_dir / "updates.csv", c.updates_csv_size);
  } else {
    write_file_atomic(run_dir / "config.toml", m.plan.to_toml(m.max_steps));
    episodes = std::make_unique<CsvFile>(run_dir / "episodes.csv", "episode,step,return,length,terminated,truncated");
    updates = std::make_unique<CsvFile>(run_dir / "updates.csv", "update,step,loss,q_mean," + value_name);
    const auto first = m.env->reset(m.plan.seed());
    m.check_observation(first, "reset()");
    c.obs.assign(first.begin(), first.end());
  }
  Progress progress(m.plan.name() + " seed " + std::to_string(m.plan.seed()), m.total_timesteps,
                    m.plan.experiment.get_double("progress_interval"));
  // TensorBoard scalars under the paper's tags, in one event file that a resumed run cuts back to
  // its checkpoint and continues, as the CSV records.
  fs::create_directories(run_dir / "tensorboard");
  if (!resume) c.tensorboard_file = event_file_name();
  EventWriter tensorboard = resume ? EventWriter::resume(run_dir / "tensorboard" / c.tensorboard_file, c.tensorboard_size)
                                   : EventWriter(run_dir / "tensorboard" / c.tensorboard_file);
  auto checkpoint = [&] {
    episodes->flush(), updates->flush(), tensorboard.flush();
    c.episodes_csv_size = episodes->size(), c.updates_csv_size = updates->size();
    c.tensorboard_size = tensorboard.flushed_size();
    c.train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - segment_start).count();
    m.write_checkpoint(run_dir);
    c.train_seconds -= std::chrono::duration<double>(std::chrono::steady_clock::now() - segment_start).count();
  };

  profile = Profile();  // from here
  while (c.t < m.total_timesteps) {
    const double explore_value = m.explorer->value(c.t);
    const QValues q_of_obs = [&] { return m.q_values(c.obs); };
    const std::int64_t action = m.explorer->act(q_of_obs, c.t, m.streams.explore);
    if (action < 0 || action >= m.n_actions)
      m.plugin_fault(fmt::format("explorer plugin '{}' chose action {} of {}", m.plan.explorer.component->name, action, m.n_actions));
    profile.lap(Profile::acting);
    const Step s = m.checked_step(*m.env, action);
    profile.lap(Profile::environment);
    ++c.t, ++c.episode_length, c.episode_return += s.reward;
    c.actions.push_back(static_cast<std::int32_t>(action));
    const bool truncated = c.episode_length >= m.max_steps;
    m.replay->add({c.obs, action, s.reward, s.observation,
                   s.terminated || (truncated && !hp.bootstrap_on_truncation), truncated});
    c.obs.assign(s.observation.begin(), s.observation.end());
    profile.lap(Profile::replay);

    if (s.terminated || truncated) {
      episodes->row(fmt::format("{},{},{},{},{:d},{:d}", c.episode, c.t, number(c.episode_return), c.episode_length,
                                s.terminated, truncated));
      tensorboard.scalar("charts/score", c.episode, static_cast<float>(c.episode_return));
      tensorboard.scalar("charts/length", c.episode, static_cast<float>(c.episode_length));
      tensorboard.scalar("charts/" + value_name, c.t, static_cast<float>(explore_value));
      episodes->flush(), updates->flush(), tensorboard.flush();
      if (c.episode_return > c.best_return) {  // the paper saves the best training episode's model
        c.best_return = c.episode_return, c.best_episode = c.episode, c.best_step = c.t;
        save_model(*m.q, run_dir / "model_best.pt");
      }
      c.return_sum += c.episode_return, c.last_return = c.episode_return;
      c.recent.push_back(c.episode_return);
      if (c.recent.size() > 20) c.recent.erase(c.recent.begin());
      ++c.episode, c.episode_return = 0, c.episode_length = 0;
      profile.lap(Profile::records);
      const auto reset = m.env->reset(std::nullopt);
      m.check_observation(reset, "reset()");
      c.obs.assign(reset.begin(), reset.end());
      profile.lap(Profile::environment);
    }

    // `t` counts the environment steps taken, as SB3's num_timesteps.
    if (c.t >= hp.learning_starts && c.t % hp.train_freq == 0) {
      const std::int64_t n = hp.gradient_steps < 0 ? hp.train_freq : hp.gradient_steps;
      for (std::int64_t g = 0; g < n; ++g) {
        Impl::UpdateStats stats;
        try {
          stats = m.gradient_step();
        } catch (const c10::Error& e) {
          m.plugin_fault(fmt::format("LibTorch failed in update {}: {}", c.update, e.what_without_backtrace()), false);
        }
        updates->row(fmt::format("{},{},{},{},{}", c.update++, c.t, number(stats.loss), number(stats.q_mean),
                                 number(explore_value)));
        tensorboard.scalar("charts/loss", c.t, stats.loss);
        tensorboard.scalar("charts/q_values", c.t, stats.q_mean);
        profile.lap(Profile::records);
      }
    }
    if (c.t >= hp.learning_starts && c.t % hp.target_update_interval == 0) {
      m.target_update(hp.tau);
      profile.lap(Profile::optimizer);
    }

    if (const int signal = g_stop_signal.load()) {
      checkpoint();
      progress.finish();
      throw Interrupted(signal, fmt::format("stopped by signal {} at step {}: checkpoint written; continue with "
                                            "engine run --resume {}",
                                            signal, c.t, run_dir.string()));
    }
    if (m.checkpoint_interval > 0 && c.t % m.checkpoint_interval == 0 && c.t < m.total_timesteps) {
      checkpoint();
      profile.lap(Profile::checkpoints);
    }
    const double mean_recent =
        c.recent.empty() ? std::nan("") : std::accumulate(c.recent.begin(), c.recent.end(), 0.0) / c.recent.size();
    progress.update(c.t, mean_recent, explore_value, value_name);
  }
  updates->flush();
  tensorboard.close();
  progress.finish();
  c.train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - segment_start).count();

  save_model(*m.q, run_dir / "model_final.pt");
  auto eval_env = m.build_environment();
  const auto eval = evaluate_greedy(*m.q, *eval_env, m.plan.env.component->name,
                                    m.plan.experiment.get_int("eval_episodes"), m.streams.eval_env_seed, m.max_steps,
                                    hp.fast_act);
  write_eval_csv(run_dir / "eval.csv", eval);
  double eval_sum = 0;
  for (const auto& e : eval) eval_sum += e.episode_return;
  const double eval_mean = eval.empty() ? std::nan("") : eval_sum / eval.size();

  char host[256] = {};
  ::gethostname(host, sizeof host - 1);
  JsonWriter json;
  json.begin_object()
      .field("experiment", m.plan.name())
      .field("seed", static_cast<std::int64_t>(m.plan.seed()))
      .field("env", m.spec.id)
      .field("total_timesteps", m.total_timesteps)
      .field("episodes", c.episode)
      .field("updates", c.update)
      .field("skipped_updates", c.skipped_updates)
      .field("parameter_count", parameter_count(*m.q));
  json.begin_object("returns")
      .field("mean", c.episode ? c.return_sum / c.episode : std::nan(""))
      .field("last", c.last_return)
      .field("best", c.best_return)
      .field("reward_threshold", m.spec.reward_threshold.value_or(std::nan("")))
      .end_object();
  json.begin_object("best_model")
      .field("file", "model_best.pt")
      .field("episode", c.best_episode)
      .field("step", c.best_step)
      .field("return", c.best_return)
      .end_object();
  json.begin_object("eval")
      .field("model", "model_final.pt")
      .field("episodes", static_cast<std::int64_t>(eval.size()))
      .field("seed", static_cast<std::int64_t>(m.streams.eval_env_seed))
      .field("mean_return", eval_mean)
      .end_object();
  m.write_provenance(json);
  // Everything above is a function of config, seed and build; this is where and how fast it ran.
  json.begin_object("timing")
      .field("wall_time_s", c.train_seconds)
      .field("steps_per_second", m.total_timesteps / c.train_seconds)
      .field("segments", c.segments)
      .field("threads", std::int64_t{m.threads})
      .field("host", std::string(host));
  json.begin_object("profile_s");  // this segment's training loop by phase
  for (int phase = 0; phase < Profile::kPhases; ++phase)
    json.field(Profile::kNames[static_cast<std::size_t>(phase)], profile.seconds(phase));
  json.end_object()
      .field("finished_at", fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(
                                                                       std::chrono::system_clock::now()))))
      .end_object();
  json.end_object();
  write_file_atomic(run_dir / "summary.json", json.str());
  std::error_code ec;
  fs::remove(run_dir / "checkpoint.rle", ec);  // a finished run has its summary; the checkpoint is spent
  fmt::print(stderr, "{} seed {}: {} episodes, last return {}, best {}, eval mean {} ({:.0f} steps/s) -> {}\n",
             m.plan.name(), m.plan.seed(), c.episode, number(c.last_return), number(c.best_return),
             eval.empty() ? "-" : number(eval_mean), m.total_timesteps / c.train_seconds, run_dir.string());
}

}  // namespace rle::engine
