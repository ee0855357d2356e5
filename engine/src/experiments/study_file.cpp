#include "experiments/study_file.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <functional>
#include <set>

#include "errors.hpp"
#include "experiments/sweep.hpp"
#include "rle/config.hpp"

namespace fs = std::filesystem;

namespace rle::engine {
namespace {

std::string origin_of(const toml::source_region& source) {
  return (source.path ? *source.path : std::string("<study>")) + ":" + std::to_string(source.begin.line) + ":" +
         std::to_string(source.begin.column);
}

[[noreturn]] void bad(const toml::node& node, const std::string& message) {
  throw BadInput(origin_of(node.source()) + ": " + message);
}

// The keys of a table, each read by its handler; anything else is refused with a "did you mean".
using Handlers = std::vector<std::pair<std::string, std::function<void(const toml::node&)>>>;
void read_table(const toml::table& table, const std::string& where, const Handlers& handlers) {
  std::vector<std::string> names;
  for (const auto& [name, handler] : handlers) names.push_back(name);
  for (const auto& [key, node] : table) {
    const std::string name(key.str());
    const auto it = std::find_if(handlers.begin(), handlers.end(), [&](const auto& h) { return h.first == name; });
    if (it == handlers.end()) bad(node, "unknown key " + where + name + did_you_mean(name, names));
    it->second(node);
  }
}

std::string text(const toml::node& node, const std::string& key) {
  if (!node.is_string()) bad(node, key + " must be a string");
  return node.as_string()->get();
}

std::int64_t count(const toml::node& node, const std::string& key, std::int64_t min) {
  if (!node.is_integer() || node.as_integer()->get() < min)
    bad(node, key + " must be an integer >= " + std::to_string(min));
  return node.as_integer()->get();
}

std::vector<std::string> texts(const toml::node& node, const std::string& key) {
  const auto* array = node.as_array();
  if (!array) bad(node, key + " must be a list of strings");
  std::vector<std::string> out;
  for (const auto& item : *array) out.push_back(text(item, key + "'s items"));
  return out;
}

// "paper" (the paper's 20), N (the first N of them) or [a, b, c].
std::vector<std::uint64_t> seeds_of(const toml::node& node, const std::string& key) {
  if (node.is_string()) {
    if (node.as_string()->get() != "paper") bad(node, key + " must be \"paper\", a count N or a list of seeds");
    return paper_seeds();
  }
  if (node.is_integer()) {
    const auto n = node.as_integer()->get();
    if (n < 1 || n > 20) bad(node, key + " = " + std::to_string(n) + ": a count must be 1..20 (the paper's seeds)");
    return paper_seeds(static_cast<std::size_t>(n));
  }
  const auto* array = node.as_array();
  if (!array || array->empty()) bad(node, key + " must be \"paper\", a count N or a list of seeds");
  std::vector<std::uint64_t> seeds;
  for (const auto& item : *array) {
    if (!item.is_integer() || item.as_integer()->get() < 0) bad(item, key + "'s items must be non-negative integers");
    seeds.push_back(static_cast<std::uint64_t>(item.as_integer()->get()));
  }
  return seeds;
}

// A label as a run name: lowercase letters and digits, every other run of characters one '_'.
std::string name_of(const std::string& label) {
  std::string out;
  for (const char c : label) {
    if (std::isalnum(static_cast<unsigned char>(c)))
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    else if (!out.empty() && out.back() != '_') out += '_';
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out;
}

const toml::table& table_of(const toml::node& node, const std::string& key) {
  if (!node.is_table()) bad(node, key + " must be a table");
  return *node.as_table();
}

}  // namespace

StudyFile read_study(const fs::path& file) {
  if (!fs::is_regular_file(file)) throw BadInput(file.string() + ": no such study file");
  toml::table doc;
  try {
    doc = toml::parse_file(file.string());
  } catch (const toml::parse_error& e) {
    throw BadInput(origin_of(e.source()) + ": " + std::string(e.description()));
  }
  StudyFile s;
  s.file = file;
  s.name = file.stem().string();
  const toml::node* compare = nullptr;
  const toml::node* dependence = nullptr;
  const toml::node* per_environment = nullptr;
  const toml::node* budgets = nullptr;
  auto study = [&](const toml::node& node) {
    read_table(
        table_of(node, "[study]"), "study.",
        {{"name", [&](const toml::node& n) { s.name = text(n, "study.name"); }},
         {"environments", [&](const toml::node& n) { s.environments = texts(n, "study.environments"); }},
         {"seeds", [&](const toml::node& n) { s.seeds = seeds_of(n, "study.seeds"); }},
         {"seeds_per_environment", [&](const toml::node& n) { per_environment = &n; }},
         {"total_timesteps", [&](const toml::node& n) { budgets = &n; }},
         {"eval_freq", [&](const toml::node& n) { s.eval_freq = count(n, "study.eval_freq", 0); }},
         {"eval_episodes", [&](const toml::node& n) { s.eval_episodes = count(n, "study.eval_episodes", 1); }},
         {"table_episodes", [&](const toml::node& n) { s.table_episodes = count(n, "study.table_episodes", 1); }},
         {"reps", [&](const toml::node& n) { s.reps = count(n, "study.reps", 1); }},
         {"score",
          [&](const toml::node& n) {
            s.score = text(n, "study.score");
            if (s.score != "final" && s.score != "best") bad(n, "study.score must be \"final\" or \"best\"");
          }},
         {"compare", [&](const toml::node& n) { compare = &n; }},
         {"tau",
          [&](const toml::node& n) {
            for (const auto& [env, value] : table_of(n, "study.tau")) {
              if (!value.is_number()) bad(value, "study.tau." + std::string(env.str()) + " must be a number");
              s.tau[std::string(env.str())] = value.value<double>().value();
            }
          }},
         {"batch_dependence", [&](const toml::node& n) { dependence = &n; }},
         {"batch_dependence_minibatches", [&](const toml::node& n) {
            s.batch_dependence_minibatches = count(n, "study.batch_dependence_minibatches", 1);
          }}});
  };
  auto experiments = [&](const toml::node& node) {
    const auto* array = node.as_array();
    if (!array || !array->is_array_of_tables()) bad(node, "experiment must be an array of tables ([[experiment]])");
    for (const auto& item : *array) {
      StudyExperiment e;
      e.origin = origin_of(item.source());
      read_table(*item.as_table(), "experiment.",
                 {{"label", [&](const toml::node& n) { e.label = text(n, "experiment.label"); }},
                  {"name", [&](const toml::node& n) { e.name = text(n, "experiment.name"); }},
                  {"config", [&](const toml::node& n) { e.config = text(n, "experiment.config"); }},
                  {"set", [&](const toml::node& n) { e.sets = texts(n, "experiment.set"); }}});
      if (e.label.empty()) bad(item, "an experiment needs a label");
      if (e.config.empty()) bad(item, "experiment '" + e.label + "' needs a config");
      if (e.config.find("{env}") == std::string::npos)
        bad(item, "experiment '" + e.label + "': its config must contain {env}, which each environment replaces");
      if (e.name.empty()) e.name = name_of(e.label);
      if (e.name.empty() || e.name != name_of(e.name))
        bad(item, "experiment '" + e.label + "': name '" + e.name + "' must be lowercase letters, digits and '_'");
      for (const auto& other : s.experiments)
        if (other.label == e.label || other.name == e.name)
          bad(item, "experiment '" + e.label + "' has the label or name of an earlier one");
      s.experiments.push_back(std::move(e));
    }
  };
  read_table(doc, "", {{"study", study}, {"experiment", experiments}});
  if (!doc.get("study")) throw BadInput(file.string() + ": no [study] table");
  if (s.seeds.empty()) s.seeds = paper_seeds();
  if (s.experiments.empty()) throw BadInput(file.string() + ": no [[experiment]]");
  if (s.environments.empty())
    throw BadInput(origin_of(doc.get("study")->source()) + ": study.environments must name at least one environment");

  std::vector<std::string> labels;
  for (const auto& e : s.experiments) labels.push_back(e.label);
  auto experiment = [&](const toml::node& n, const std::string& key) {
    const std::string label = text(n, key);
    if (std::find(labels.begin(), labels.end(), label) == labels.end())
      bad(n, key + ": no experiment '" + label + "'" + did_you_mean(label, labels));
    return label;
  };
  auto environment = [&](const toml::node& n, const std::string& env) {
    if (std::find(s.environments.begin(), s.environments.end(), env) == s.environments.end())
      bad(n, "no environment '" + env + "' in study.environments" + did_you_mean(env, s.environments));
  };
  if (compare) {
    const auto* pairs = compare->as_array();
    if (!pairs) bad(*compare, "study.compare must be a list of [X, Y] pairs of experiment labels");
    for (const auto& pair : *pairs) {
      const auto* xy = pair.as_array();
      if (!xy || xy->size() != 2) bad(pair, "study.compare's items must be [X, Y] pairs of experiment labels");
      s.compare.emplace_back(experiment(*xy->get(0), "study.compare"), experiment(*xy->get(1), "study.compare"));
    }
  }
  if (dependence) {
    const auto* names = dependence->as_array();
    if (!names) bad(*dependence, "study.batch_dependence must be a list of experiment labels");
    for (const auto& n : *names) s.batch_dependence.push_back(experiment(n, "study.batch_dependence"));
  }
  if (per_environment)
    for (const auto& [env, seeds] : table_of(*per_environment, "study.seeds_per_environment")) {
      environment(seeds, std::string(env.str()));
      s.seeds_per_environment[std::string(env.str())] =
          seeds_of(seeds, "study.seeds_per_environment." + std::string(env.str()));
    }
  if (budgets)
    for (const auto& [env, steps] : table_of(*budgets, "study.total_timesteps")) {
      environment(steps, std::string(env.str()));
      s.total_timesteps[std::string(env.str())] = count(steps, "study.total_timesteps." + std::string(env.str()), 1);
    }
  for (const auto& [key, node] : *doc.get("study")->as_table())
    s.origins["study." + std::string(key.str())] = origin_of(node.source());
  return s;
}

}  // namespace rle::engine
