// The python environment plugin's host (python.cpp opens it): a Python object with Gymnasium's
// API as an rle::Environment. Its spec comes from the object's spaces (a Discrete action space, a
// Box observation space flattened to float32) and its `spec` (id, time limit, reward threshold);
// the GIL is held only while Python runs. Whatever Python raises leaves as one line naming the
// object, the call and the exception's last line.
#include <pybind11/embed.h>
#include <pybind11/numpy.h>

#include <algorithm>
#include <mutex>
#include <string>

#include "rle/environment.hpp"

namespace py = pybind11;

namespace {

// The interpreter of the process, or one started here once (never finalized: plugins are never
// unloaded), without Python's signal handlers, so that SIGINT stays the engine's.
void ensure_interpreter() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (Py_IsInitialized()) return;
    Py_InitializeEx(0);
    PyEval_SaveThread();  // the GIL is taken call by call from now on
  });
}

// The last line of the Python exception in flight, as traceback.format_exception_only gives it.
std::string last_line(py::error_already_set& e) {
  try {
    const py::list lines = py::module_::import("traceback").attr("format_exception_only")(e.type(), e.value());
    std::string line = py::str(lines[lines.size() - 1]);
    line.erase(line.find_last_not_of(" \n") + 1);
    return line.substr(line.rfind('\n') + 1);
  } catch (const py::error_already_set&) {
    return e.what();
  }
}

// A Python object released with the GIL held (or left alone once the interpreter is gone), also
// when a constructor throws.
struct Held {
  py::object object;
  Held() = default;
  Held& operator=(py::object o) {
    object = std::move(o);
    return *this;
  }
  ~Held() {
    if (!Py_IsInitialized() || _Py_IsFinalizing()) {
      object.release();
      return;
    }
    py::gil_scoped_acquire gil;
    object = py::object();
  }
};

class PythonEnvironment final : public rle::Environment {
 public:
  explicit PythonEnvironment(const rle::ConfigView& config)
      : source_(config.get_string("entry_point").empty() ? config.get_string("id") : config.get_string("entry_point")) {
    if (config.get_string("entry_point").empty() == config.get_string("id").empty())
      throw rle::ConfigError("env.entry_point",
                             "set env.entry_point (\"module:name\") or env.id (a Gymnasium id), one of them");
    ensure_interpreter();
    python("", [&] { build(config); });
  }

  const rle::EnvSpec& spec() const override { return spec_; }

  std::span<const float> reset(std::optional<std::uint64_t> seed) override {
    python(" reset()", [&] {
      const py::tuple out = env_.object.attr("reset")(py::arg("seed") = seed ? py::cast(*seed) : py::none());
      observe(out[0]);
    });
    return observation_;
  }

  rle::Step step(std::int64_t action) override {
    if (action < 0 || action >= spec_.action.n)
      throw rle::EnvironmentError(source_ + ": action " + std::to_string(action) + " is not in Discrete(" +
                                  std::to_string(spec_.action.n) + ")");
    rle::Step s;
    python(" step()", [&] {
      const py::tuple out = env_.object.attr("step")(action + start_);
      if (out.size() != 5)
        throw rle::EnvironmentError("step() returned " + std::to_string(out.size()) + " values, not 5");
      observe(out[0]);
      s.reward = out[1].cast<double>();
      s.terminated = out[2].cast<bool>();
      if (out[3].cast<bool>())
        throw rle::EnvironmentError(
            "step() returned truncated=True: the engine applies the time limit (env.max_episode_steps)");
    });
    s.observation = observation_;
    return s;
  }

  // The object's rgb_array frame, drawn as runs of pixels of one colour.
  void render(rle::Canvas& canvas) const override {
    if (spec_.frame_width == 0) throw rle::EnvironmentError(source_ + " does not render (env.render = false)");
    std::vector<std::uint8_t> rgb;
    python(" render()", [&] { rgb = frame(); });
    const int w = spec_.frame_width;
    for (int y = 0; y < spec_.frame_height; ++y)
      for (int x0 = 0; x0 < w;) {
        const std::uint8_t* p = &rgb[3 * (static_cast<std::size_t>(y) * w + x0)];
        int x1 = x0 + 1;
        while (x1 < w && std::equal(p, p + 3, &rgb[3 * (static_cast<std::size_t>(y) * w + x1)])) ++x1;
        const rle::Point box[] = {{x0 - 0.5, y - 0.5}, {x1 - 0.5, y - 0.5}, {x1 - 0.5, y + 0.5}, {x0 - 0.5, y + 0.5}};
        canvas.polygon(box, {p[0], p[1], p[2]}, rle::Edge::hard);
        x0 = x1;
      }
  }

 private:
  // Runs f with the GIL; a Python exception becomes an EnvironmentError of one line naming the
  // object and `call` (" step()"; "" while building).
  template <class F>
  void python(const char* call, F&& f) const {
    py::gil_scoped_acquire gil;
    try {
      f();
    } catch (py::error_already_set& e) {
      throw rle::EnvironmentError(source_ + call + " raised " + last_line(e));
    } catch (const py::cast_error& e) {
      throw rle::EnvironmentError(source_ + call + " returned a value of the wrong type: " + e.what());
    } catch (const rle::ConfigError&) {
      throw;
    } catch (const rle::EnvironmentError& e) {
      throw rle::EnvironmentError(source_ + call + ": " + e.what());
    }
  }

  void build(const rle::ConfigView& config) {
    if (const auto& dir = config.get_string("python_path"); !dir.empty())
      py::module_::import("sys").attr("path").attr("insert")(0, dir);
    py::dict kwargs;
    try {
      kwargs = py::module_::import("json").attr("loads")(config.get_string("kwargs"));
    } catch (const py::error_already_set& e) {
      throw rle::ConfigError("env.kwargs", "env.kwargs is not a JSON object: " +
                                               std::string(e.what()).substr(0, std::string(e.what()).find('\n')));
    } catch (const py::cast_error&) {
      throw rle::ConfigError("env.kwargs", "env.kwargs is not a JSON object");
    }
    if (config.get_bool("render")) kwargs["render_mode"] = "rgb_array";
    if (!config.get_string("id").empty()) {
      env_ = py::module_::import("gymnasium").attr("make")(config.get_string("id"), **kwargs).attr("unwrapped");
    } else {
      const auto colon = source_.find(':');
      if (colon == std::string::npos) throw rle::EnvironmentError("env.entry_point must be \"module:name\"");
      py::object made = py::module_::import(source_.substr(0, colon).c_str());
      for (const auto& part : py::str(source_.substr(colon + 1)).attr("split")(".")) made = made.attr(part);
      env_ = made(**kwargs);
    }
    read_spec(config.get_bool("render"));
  }

  void read_spec(bool renders) {
    const py::object actions = env_.object.attr("action_space"), observations = env_.object.attr("observation_space");
    const std::string action_type = py::str(py::type::of(actions).attr("__name__"));
    if (action_type != "Discrete" || !py::hasattr(actions, "n"))
      throw rle::EnvironmentError("its action space is a " + action_type + ", not a Discrete");
    spec_.action.n = actions.attr("n").cast<std::int64_t>();
    start_ = py::hasattr(actions, "start") ? actions.attr("start").cast<std::int64_t>() : 0;
    const std::string observation_type = py::str(py::type::of(observations).attr("__name__"));
    if (observation_type != "Box")
      throw rle::EnvironmentError("its observation space is a " + observation_type + ", not a Box");
    const auto bound = [&](const char* name) {
      const auto values =
          py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(observations.attr(name));
      return std::vector<float>(values.data(), values.data() + values.size());
    };
    spec_.observation.low = bound("low");
    spec_.observation.high = bound("high");
    spec_.observation.shape = {static_cast<std::int64_t>(spec_.observation.low.size())};
    observation_.resize(spec_.observation.low.size());
    spec_.id = source_;
    if (const py::object gym_spec = py::getattr(env_.object, "spec", py::none()); !gym_spec.is_none()) {
      spec_.id = py::str(gym_spec.attr("id"));
      if (const py::object limit = gym_spec.attr("max_episode_steps"); !limit.is_none())
        spec_.max_episode_steps = limit.cast<std::int64_t>();
      if (const py::object threshold = gym_spec.attr("reward_threshold"); !threshold.is_none())
        spec_.reward_threshold = threshold.cast<double>();
    }
    if (renders) {
      env_.object.attr("reset")(py::arg("seed") = 0);  // a frame needs a state; the engine reseeds before use
      const auto image =
          py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(env_.object.attr("render")());
      if (!image || image.ndim() != 3 || image.shape(2) != 3)
        throw rle::EnvironmentError("render() returned no (height, width, 3) RGB array");
      spec_.frame_width = static_cast<int>(image.shape(1));
      spec_.frame_height = static_cast<int>(image.shape(0));
    }
  }

  void observe(const py::handle& observation) {
    const auto values = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(observation);
    if (!values || static_cast<std::size_t>(values.size()) != observation_.size())
      throw rle::EnvironmentError("returned an observation of " + std::to_string(values ? values.size() : 0) +
                                  " values, not " + std::to_string(observation_.size()));
    std::copy(values.data(), values.data() + values.size(), observation_.begin());
  }

  std::vector<std::uint8_t> frame() const {
    const auto image =
        py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(env_.object.attr("render")());
    if (!image || image.ndim() != 3 || image.shape(0) != spec_.frame_height || image.shape(1) != spec_.frame_width ||
        image.shape(2) != 3)
      throw rle::EnvironmentError("render() returned no " + std::to_string(spec_.frame_height) + " x " +
                                  std::to_string(spec_.frame_width) + " x 3 RGB array");
    return {image.data(), image.data() + image.size()};
  }

  std::string source_;  // the entry point or id, naming the object in messages
  Held env_;
  rle::EnvSpec spec_;
  std::int64_t start_ = 0;  // the Discrete space's first action
  std::vector<float> observation_;
};

}  // namespace

extern "C" __attribute__((visibility("default"))) rle::Environment* rle_python_host_make(
    const rle::ConfigView& config) {
  return new PythonEnvironment(config);
}
