// rle's Python extension, _rle: environments stepped one or N at a time, and run directories read
// through the engine's own definitions of their files (io/run_files.hpp). rle/__init__.py builds
// Gymnasium's API on it; nothing here knows a plugin by name.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <signal.h>

#include <cstring>
#include <mutex>

#include <fmt/format.h>

#include "contracts/acting.hpp"
#include "contracts/components.hpp"
#include "envs.hpp"
#include "errors.hpp"
#include "io/csv.hpp"
#include "io/run_files.hpp"
#include "render/frame.hpp"
#include "rle/network.hpp"
#include "runtime/stop.hpp"
#include "runtime/threads.hpp"
#include "setup/load.hpp"
#include "train/model_io.hpp"
#include "train/run_directory.hpp"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace rle::python {
namespace {

// A Python value as a config value, or TypeError naming the key.
Value config_value(const std::string& where, const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>();
  if (py::isinstance<py::int_>(value)) return value.cast<std::int64_t>();
  if (py::isinstance<py::float_>(value)) return value.cast<double>();
  if (py::isinstance<py::str>(value)) return value.cast<std::string>();
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    IntList list;
    for (const auto& item : value) {
      if (!py::isinstance<py::int_>(item) || py::isinstance<py::bool_>(item))
        throw py::type_error(fmt::format("{}: a list value must hold integers only", where));
      list.push_back(item.cast<std::int64_t>());
    }
    return list;
  }
  throw py::type_error(
      fmt::format("{}: a value of type {} is not a config value (bool, int, float, str or a list of int)", where,
                  py::str(py::type::of(value).attr("__name__")).cast<std::string>()));
}

EnvRequest request_of(const std::string& name, const py::dict& keys, const std::vector<fs::path>& plugin_path,
                      const fs::path& own_plugins, bool time_limit) {
  EnvRequest request{name, {}, plugin_path, own_plugins, time_limit};
  for (const auto& [key, value] : keys) {
    const auto k = py::str(key).cast<std::string>();
    request.keys[k] = config_value(fmt::format("rle.make('{}', {}=...)", name, k), value);
  }
  return request;
}

// An action as Gymnasium's Discrete space takes it: a Python int or a NumPy integer (a scalar or a
// 0-d array); anything else is a TypeError.
std::int64_t action_of(const std::string& name, const py::handle& action) {
  const auto numpy = py::module_::import("numpy");
  if (py::isinstance<py::int_>(action) || py::isinstance(action, numpy.attr("integer")))
    return action.cast<std::int64_t>();
  if (py::isinstance<py::array>(action)) {
    const auto array = py::reinterpret_borrow<py::array>(action);
    const char kind = array.dtype().kind();
    if (array.ndim() == 0 && (kind == 'i' || kind == 'u')) return array.attr("item")().cast<std::int64_t>();
  }
  throw py::type_error(fmt::format("rle.make('{}'): step() takes an integer action, not {}", name,
                                   py::str(py::type::of(action).attr("__name__")).cast<std::string>()));
}

py::array_t<float> copy_of(std::span<const float> values, const std::vector<std::int64_t>& shape) {
  py::array_t<float> out(std::vector<py::ssize_t>(shape.begin(), shape.end()));
  std::memcpy(out.mutable_data(), values.data(), values.size() * sizeof(float));
  return out;
}

py::array_t<std::uint8_t> image_of(const engine::Frame& frame) {
  py::array_t<std::uint8_t> out({frame.height, frame.width, 3});
  std::memcpy(out.mutable_data(), frame.rgb.data(), frame.rgb.size());
  return out;
}

py::dict spec_of(const Stepper& stepper) {
  const EnvSpec& spec = stepper.spec();
  py::dict out;
  out["name"] = stepper.name();
  out["id"] = spec.id;
  out["observation_shape"] = py::tuple(py::cast(spec.observation.shape));
  out["observation_low"] = copy_of(spec.observation.low, spec.observation.shape);
  out["observation_high"] = copy_of(spec.observation.high, spec.observation.shape);
  out["n_actions"] = spec.action.n;
  out["max_episode_steps"] = stepper.time_limit() > 0 ? py::cast(stepper.time_limit()) : py::none();
  out["default_max_episode_steps"] = spec.max_episode_steps > 0 ? py::cast(spec.max_episode_steps) : py::none();
  out["reward_threshold"] = py::cast(spec.reward_threshold);
  out["renders"] = engine::renders(spec);
  out["frame_size"] = py::make_tuple(spec.frame_width, spec.frame_height);
  return out;
}

class Env {
 public:
  explicit Env(const EnvRequest& request) : stepper_(environment_plan(request), request.time_limit) {}
  py::dict spec() const { return spec_of(stepper_); }
  py::array_t<float> reset(std::optional<std::uint64_t> seed) {
    return copy_of(stepper_.reset(seed), stepper_.spec().observation.shape);
  }
  py::tuple step(const py::handle& action) {
    const Transition t = stepper_.step(action_of(stepper_.name(), action));
    return py::make_tuple(copy_of(t.observation, stepper_.spec().observation.shape), t.reward, t.terminated,
                          t.truncated);
  }
  py::array_t<std::uint8_t> render(std::optional<int> width, std::optional<int> height) const {
    const EnvSpec& spec = stepper_.spec();
    return image_of(engine::render_frame(stepper_.environment(), width.value_or(spec.frame_width),
                                         height.value_or(spec.frame_height)));
  }

 private:
  Stepper stepper_;
};

// N environments of one plan stepped in one call, reset as Gymnasium 0.29.1's SyncVectorEnv resets
// them (autoreset: an episode's last observation is returned apart, the reset's in its place).
class VecEnv {
 public:
  VecEnv(const EnvRequest& request, std::int64_t num_envs) {
    if (num_envs < 1) throw engine::BadInput(fmt::format("rle.make_vec('{}'): num_envs must be >= 1", request.name));
    const engine::Plan plan = environment_plan(request);
    for (std::int64_t i = 0; i < num_envs; ++i) envs_.emplace_back(plan, request.time_limit);
    width_ = envs_.front().spec().observation.size();
    observations_.resize(envs_.size() * width_);
  }
  std::int64_t num_envs() const { return static_cast<std::int64_t>(envs_.size()); }
  py::dict spec() const { return spec_of(envs_.front()); }

  py::array_t<float> reset(const std::vector<std::optional<std::uint64_t>>& seeds) {
    if (seeds.size() != envs_.size())
      throw engine::BadInput(
          fmt::format("rle.make_vec('{}'): {} seeds for {} environments", envs_[0].name(), seeds.size(), envs_.size()));
    for (std::size_t i = 0; i < envs_.size(); ++i) store(i, envs_[i].reset(seeds[i]));
    return batch(observations_, envs_.size());
  }

  // (observations, rewards, terminated, truncated, indices of the episodes that ended, their last
  // observations)
  py::tuple step(const py::array& actions) {
    const auto chosen = actions_of(actions);
    const std::size_t n = envs_.size();
    py::array_t<double> rewards(static_cast<py::ssize_t>(n));
    py::array_t<bool> terminated(static_cast<py::ssize_t>(n)), truncated(static_cast<py::ssize_t>(n));
    ended_.clear();
    last_.clear();
    for (std::size_t i = 0; i < n; ++i) {
      const Transition t = envs_[i].step(chosen[i]);
      rewards.mutable_at(i) = t.reward;
      terminated.mutable_at(i) = t.terminated;
      truncated.mutable_at(i) = t.truncated;
      if (t.terminated || t.truncated) {
        ended_.push_back(static_cast<std::int64_t>(i));
        last_.insert(last_.end(), t.observation.begin(), t.observation.end());
        store(i, envs_[i].reset(std::nullopt));
      } else {
        store(i, t.observation);
      }
    }
    py::array_t<std::int64_t> ended(static_cast<py::ssize_t>(ended_.size()));
    std::copy(ended_.begin(), ended_.end(), ended.mutable_data());
    return py::make_tuple(batch(observations_, n), rewards, terminated, truncated, ended, batch(last_, ended_.size()));
  }

  py::array_t<std::uint8_t> render(std::int64_t index) const {
    const Stepper& stepper = envs_.at(static_cast<std::size_t>(index));
    return image_of(engine::render_frame(stepper.environment()));
  }

 private:
  void store(std::size_t i, std::span<const float> observation) {
    std::copy(observation.begin(), observation.end(), observations_.begin() + static_cast<std::ptrdiff_t>(i * width_));
  }
  py::array_t<float> batch(const std::vector<float>& values, std::size_t rows) const {
    std::vector<std::int64_t> shape{static_cast<std::int64_t>(rows)};
    const auto& single = envs_.front().spec().observation.shape;
    shape.insert(shape.end(), single.begin(), single.end());
    return copy_of({values.data(), rows * width_}, shape);
  }
  // One integer action per environment.
  std::vector<std::int64_t> actions_of(const py::array& actions) const {
    const char kind = actions.dtype().kind();
    if ((kind != 'i' && kind != 'u') || actions.ndim() != 1 || actions.shape(0) != num_envs())
      throw py::type_error(fmt::format("rle.make_vec('{}'): step() takes an integer array of shape ({},), not {} {}",
                                       envs_[0].name(), envs_.size(), py::str(actions.dtype()).cast<std::string>(),
                                       py::str(actions.attr("shape")).cast<std::string>()));
    const auto as_int64 = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(actions);
    std::vector<std::int64_t> chosen(as_int64.data(), as_int64.data() + as_int64.size());
    const std::int64_t n = envs_[0].spec().action.n;
    for (std::size_t i = 0; i < chosen.size(); ++i)  // all checked before any environment steps
      if (chosen[i] < 0 || chosen[i] >= n)
        throw engine::BadInput(fmt::format("rle.make_vec('{}'): action {} of environment {} is not in Discrete({})",
                                           envs_[0].name(), chosen[i], i, n));
    return chosen;
  }

  std::vector<Stepper> envs_;
  std::size_t width_ = 0;
  std::vector<float> observations_, last_;
  std::vector<std::int64_t> ended_;
};

// --- run directories -------------------------------------------------------------------------

template <class T>
const char* numpy_format() {
  if constexpr (std::is_same_v<T, bool>) return "?";
  else if constexpr (std::is_same_v<T, std::int64_t>) return "<i8";
  else if constexpr (std::is_same_v<T, float>) return "<f4";
  else return "<f8";
}

// A record file as a NumPy structured array, a field per column of Row's definition; `named`
// names the column the file names (updates.csv's explorer value).
template <class Row>
py::array records(const fs::path& path, const std::string& named = {}) {
  const std::vector<Row> rows = engine::read_rows<Row>(path);
  py::list fields;
  std::apply(
      [&](const auto&... c) {
        ((fields.append(py::make_tuple(c.name.empty() ? named : std::string(c.name),
                                       numpy_format<std::remove_cvref_t<decltype(Row{}.*(c.member))>>()))),
         ...);
      },
      Row::columns());
  py::array out(py::dtype::from_args(fields), std::vector<py::ssize_t>{static_cast<py::ssize_t>(rows.size())});
  auto* p = static_cast<char*>(out.mutable_data());
  for (const Row& row : rows)
    std::apply(
        [&](const auto&... c) {
          ((std::memcpy(p, &(row.*(c.member)), sizeof(row.*(c.member))), p += sizeof(row.*(c.member))), ...);
        },
        Row::columns());
  return out;
}

py::array read_records(const fs::path& path, const std::string& kind) {
  if (kind == "episodes") return records<engine::EpisodeRow>(path);
  if (kind == "evals") return records<engine::EvaluationRow>(path);
  if (kind == "eval") return records<engine::EvalEpisodeRow>(path);
  if (kind == "trace") return records<engine::TraceRow>(path);
  if (kind == "updates") {
    const auto& header = engine::CsvTable(path).header();
    return records<engine::UpdateRow>(path, header.size() >= 5 ? header[4] : "explore_value");
  }
  throw py::value_error("no record kind '" + kind + "'");
}

py::dict run_paths(const fs::path& dir) {
  const engine::RunFiles files(dir);
  py::dict out;
  out["config"] = files.config();
  out["episodes"] = files.episodes();
  out["updates"] = files.updates();
  out["evals"] = files.evaluations();
  out["eval"] = files.final_eval();
  out["summary"] = files.summary();
  out["checkpoint"] = files.checkpoint();
  out["tensorboard"] = files.tensorboard();
  return out;
}

// A run's model, as greedy play uses it: Q(s, .) of one observation at a time, in eval mode.
class Model {
 public:
  Model(const fs::path& run_dir, const std::string& model, const std::vector<fs::path>& plugin_path)
      : dir_(run_dir),
        setup_(engine::load_run_setup(run_dir, plugin_path)),
        spec_(engine::make_environment(setup_.plan)->spec()),
        network_(engine::make_network(setup_.plan, spec_)),
        act_(spec_.action.n) {
    engine::load_model(*network_, engine::RunFiles(run_dir).model(model));
    network_->eval();
  }

  // One row of Q-values per row of `observations` (N, observation size).
  py::array_t<float> q_values(const py::array& observations) {
    const auto obs = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(observations);
    const std::int64_t width = spec_.observation.size();
    if (!obs || obs.ndim() != 2 || obs.shape(1) != width)
      throw py::value_error(fmt::format("{}: observations must be an array of shape (N, {})", dir_.string(), width));
    const auto n_actions = static_cast<py::ssize_t>(spec_.action.n);
    py::array_t<float> out({obs.shape(0), n_actions});
    for (py::ssize_t i = 0; i < obs.shape(0); ++i) {
      const auto q = act_(*network_, {obs.data(i, 0), static_cast<std::size_t>(width)}, true);
      if (static_cast<py::ssize_t>(q.size()) != n_actions)
        throw engine::RunFailure(
            fmt::format("{}: the network gave {} Q-values for {} actions", dir_.string(), q.size(), n_actions));
      std::copy(q.begin(), q.end(), out.mutable_data(i, 0));
    }
    return out;
  }

 private:
  fs::path dir_;
  engine::Setup setup_;
  EnvSpec spec_;
  std::shared_ptr<QNetwork> network_;
  engine::ActingQValues act_;
};

// --- training ------------------------------------------------------------------------------

// engine run in this process: LibTorch set up as the engine sets it (once), the engine's SIGINT
// and SIGTERM handlers while it trains (the first signal checkpoints and stops the run, as on the
// command line; Python's handlers come back after), the GIL released meanwhile (a python
// environment takes it call by call). A stopped run is a KeyboardInterrupt.
template <class F>
void train(F&& f) {
  static std::once_flag torch;
  std::call_once(torch, [] { engine::configure_torch(1); });
  struct sigaction saved[2];
  const int signals[2] = {SIGINT, SIGTERM};
  for (int i = 0; i < 2; ++i) sigaction(signals[i], nullptr, &saved[i]);
  engine::clear_stop_request();
  engine::install_stop_handlers();
  std::optional<std::string> interrupted;
  try {
    py::gil_scoped_release released;
    f();
  } catch (const engine::Interrupted& e) {
    interrupted = e.what();
  } catch (...) {
    for (int i = 0; i < 2; ++i) sigaction(signals[i], &saved[i], nullptr);
    throw;
  }
  for (int i = 0; i < 2; ++i) sigaction(signals[i], &saved[i], nullptr);
  if (interrupted) {
    PyErr_SetString(PyExc_KeyboardInterrupt, interrupted->c_str());
    throw py::error_already_set();
  }
}

fs::path train_run(const fs::path& config, const std::vector<std::string>& sets, std::optional<std::int64_t> seed,
                   const fs::path& out, bool overwrite, const std::vector<fs::path>& plugin_path) {
  auto setup = engine::load_setup(config, {sets, seed}, plugin_path);
  fs::path run_dir;
  train([&] { run_dir = engine::train_new_run(std::move(setup.plan), out, overwrite, 1); });
  return run_dir;
}

void resume_run(const fs::path& run_dir, const std::vector<fs::path>& plugin_path) {
  train([&] { engine::resume_run(run_dir, plugin_path, 1); });
}

}  // namespace
}  // namespace rle::python

PYBIND11_MODULE(_rle, m) {
  using namespace rle::python;
  m.doc() = "rle's native module: environments and run directories (use the rle package)";
  static py::exception<rle::Error> error(m, "Error", PyExc_ValueError);
  static py::exception<rle::engine::RunFailure> run_failure(m, "RunFailure", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const rle::Error& e) {
      error(e.what());
    } catch (const rle::engine::RunFailure& e) {
      run_failure(e.what());
    }
  });
  m.attr("version") = RLE_SDK_VERSION;

  py::class_<Env>(m, "Env")
      .def(py::init([](const std::string& name, const py::dict& keys, const std::vector<fs::path>& plugin_path,
                       const fs::path& own_plugins,
                       bool time_limit) { return Env(request_of(name, keys, plugin_path, own_plugins, time_limit)); }),
           py::arg("name"), py::arg("keys"), py::arg("plugin_path"), py::arg("own_plugins"), py::arg("time_limit"))
      .def("spec", &Env::spec)
      .def("reset", &Env::reset, py::arg("seed"))
      .def("step", &Env::step, py::arg("action"))
      .def("render", &Env::render, py::arg("width") = py::none(), py::arg("height") = py::none());
  py::class_<VecEnv>(m, "VecEnv")
      .def(py::init([](const std::string& name, std::int64_t num_envs, const py::dict& keys,
                       const std::vector<fs::path>& plugin_path, const fs::path& own_plugins, bool time_limit) {
             return VecEnv(request_of(name, keys, plugin_path, own_plugins, time_limit), num_envs);
           }),
           py::arg("name"), py::arg("num_envs"), py::arg("keys"), py::arg("plugin_path"), py::arg("own_plugins"),
           py::arg("time_limit"))
      .def_property_readonly("num_envs", &VecEnv::num_envs)
      .def("spec", &VecEnv::spec)
      .def("reset", &VecEnv::reset, py::arg("seeds"))
      .def("step", &VecEnv::step, py::arg("actions"))
      .def("render", &VecEnv::render, py::arg("index"));
  m.def(
      "environment_names",
      [](const std::vector<fs::path>& plugin_path, const fs::path& own_plugins) {
        return environment_names({"", {}, plugin_path, own_plugins, true});
      },
      py::arg("plugin_path"), py::arg("own_plugins"));
  m.def("run_paths", &run_paths, py::arg("run_dir"));
  m.def(
      "model_path", [](const fs::path& dir, const std::string& name) { return rle::engine::RunFiles(dir).model(name); },
      py::arg("run_dir"), py::arg("model"));
  m.def(
      "eval_paths",
      [](const fs::path& dir, const std::string& model) {
        const rle::engine::RunFiles files(dir);
        return py::make_tuple(files.eval(model), files.trace(model));
      },
      py::arg("run_dir"), py::arg("model"));
  m.def("read_records", &read_records, py::arg("path"), py::arg("kind"));
  m.def(
      "read_summary", [](const fs::path& path) { return rle::engine::summary_json(rle::engine::read_summary(path)); },
      py::arg("path"));
  m.def("train", &train_run, py::arg("config"), py::arg("sets"), py::arg("seed"), py::arg("out"), py::arg("overwrite"),
        py::arg("plugin_path"));
  m.def("resume", &resume_run, py::arg("run_dir"), py::arg("plugin_path"));
  py::class_<Model>(m, "Model")
      .def(py::init<const fs::path&, const std::string&, const std::vector<fs::path>&>(), py::arg("run_dir"),
           py::arg("model"), py::arg("plugin_path"))
      .def("q_values", &Model::q_values, py::arg("observations"));
}
