#include "cli/command_line.hpp"

#include <algorithm>
#include <iostream>

#include "errors.hpp"
#include "rle/config.hpp"
#include "rle/plugin.hpp"
#include "runtime/blas.hpp"

namespace rle::engine::cli {
namespace {

constexpr const char* kDescription =
    "rle trains DQN-family agents whose environment, Q-network, replay buffer and explorer are\n"
    "plugins chosen by name in a TOML config.";
constexpr const char* kFooter =
    "engine COMMAND --help shows a command's options. Exit codes: 0 ok, 1 runtime failure,\n"
    "2 bad input (config, plugin, command line).";
constexpr std::size_t kCommandColumn = 20, kOptionColumn = 26, kWidth = 100;

bool is_positional(const CLI::Option* option) { return !option->nonpositional(); }

// "CONFIG", "RUN_DIR STATE_DICT.json": how a command's positional arguments are shown.
std::string positionals_of(const CLI::App* command) {
  std::string out;
  for (const CLI::Option* o : command->get_options(is_positional)) out += " " + o->get_type_name();
  return out;
}

std::vector<const CLI::App*> commands_of(const CLI::App* app) {
  return app->get_subcommands([](const CLI::App* c) { return !c->get_group().empty(); });
}

// `text` wrapped at kWidth columns, every line but the first indented by `indent`.
std::string wrapped(const std::string& text, std::size_t first_column, std::size_t indent) {
  std::string out;
  std::size_t column = first_column;
  for (std::size_t start = 0; start < text.size();) {
    const std::size_t end = std::min(text.find(' ', start), text.size());
    const std::string word = text.substr(start, end - start);
    if (column > indent && column + 1 + word.size() > kWidth) {
      out += "\n" + std::string(indent, ' ');
      column = indent;
    } else if (column > indent) {
      out += " ";
      ++column;
    }
    out += word;
    column += word.size();
    start = end + 1;
  }
  return out;
}

// What an option takes and means: "--set TABLE.KEY=VALUE", its help, "(repeatable)", its default.
std::string option_line(const CLI::Option* option) {
  std::string name = option->get_name();
  if (option->get_expected_max() > 0) name += " " + option->get_type_name();
  std::string help = option->get_description();
  if (option->get_multi_option_policy() == CLI::MultiOptionPolicy::TakeAll) help += " (repeatable)";
  if (!option->get_default_str().empty()) help += " (default: " + option->get_default_str() + ")";
  std::string line = "  " + name;
  line += line.size() + 2 <= kOptionColumn ? std::string(kOptionColumn - line.size(), ' ')
                                           : "\n" + std::string(kOptionColumn, ' ');
  return line + wrapped(help, kOptionColumn, kOptionColumn) + "\n";
}

// rle's help layout: a usage line, the description, then the commands (of `engine`) or the
// options (of a command), one per line.
class Formatter : public CLI::FormatterBase {
 public:
  std::string make_help(const CLI::App* app, std::string, CLI::AppFormatMode) const override {
    if (!app->get_parent()) {
      std::string out = std::string("usage: engine COMMAND [ARGS]\n\n") + kDescription + "\n\ncommands:\n";
      for (const CLI::App* c : commands_of(app)) {
        const std::string name = "  " + c->get_name() + positionals_of(c);
        out += name + std::string(name.size() + 2 <= kCommandColumn ? kCommandColumn - name.size() : 2, ' ') +
               c->get_description() + "\n";
      }
      return out + "\n" + kFooter + "\n";
    }
    std::string out = "usage: engine " + app->get_name() + positionals_of(app) + " [options]\n\n" + app->get_footer() +
                      "\n\noptions:\n";
    for (const CLI::Option* o : app->get_options([](const CLI::Option* o) { return o->nonpositional(); }))
      if (o->get_name() != "--help") out += option_line(o);
    return out;
  }
};

std::vector<std::string> option_names(const CLI::App* command) {
  std::vector<std::string> names;
  for (const CLI::Option* o : command->get_options([](const CLI::Option* o) { return o->nonpositional(); }))
    names.push_back(o->get_name());
  return names;
}

std::vector<std::string> command_names(const CLI::App* app) {
  std::vector<std::string> names;
  for (const CLI::App* c : commands_of(app)) names.push_back(c->get_name());
  return names;
}

std::string version() { return versions() + " (" RLE_BUILD_FINGERPRINT ")\nBLAS: " + blas_description() + "\n"; }

}  // namespace

// The engine is built from the SDK it ships, so the two share the project's version.
std::string versions() {
  return "rle " RLE_SDK_VERSION ", SDK " RLE_SDK_VERSION ", plugin ABI " + std::to_string(RLE_ABI_VERSION);
}

CommandLine::CommandLine() : app_(kDescription, "engine") {
  app_.formatter(std::make_shared<Formatter>());
  // An option given twice takes its last value; repeatable options say so (add_repeatable).
  app_.option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app_.require_subcommand(1);
  const auto print_version = [] {
    std::cout << version();
    throw CLI::Success();
  };
  app_.add_flag_callback("--version", print_version,
                         "print the version, the plugin ABI, the build fingerprint and the BLAS");
  // `engine help` is `engine --help`.
  app_.add_subcommand("help")->group("")->allow_extras()->callback([] { throw CLI::CallForHelp(); });
}

// What `engine --help` prints (App::help() would print the help of a command given after it).
std::string CommandLine::overview() const {
  return app_.get_formatter()->make_help(&app_, "", CLI::AppFormatMode::Normal);
}

CLI::App& CommandLine::add_command(const std::string& name, const std::string& summary,
                                   const std::string& description) {
  CLI::App& command = *app_.add_subcommand(name, summary);
  command.footer(description);
  return command;
}

int CommandLine::run(int argc, char** argv) {
  if (argc < 2) {  // no command at all: the overview, as for --help, but a bad command line
    std::cout << overview();
    return 2;
  }
  try {
    app_.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    const auto chosen = app_.get_subcommands();
    const bool command = !chosen.empty() && chosen.front()->get_name() != "help";
    std::cout << (command ? chosen.front()->help() : overview());
    return 0;
  } catch (const CLI::Success&) {  // --version
    return 0;
  } catch (const CLI::ParseError& e) {
    bad_command_line(e);
  }
  const CLI::App* chosen = app_.get_subcommands().front();
  for (const auto& c : commands_)
    if (c.app == chosen) return c.run();
  throw std::logic_error("engine: no command " + chosen->get_name());
}

void CommandLine::bad_command_line(const CLI::ParseError& error) const {
  const auto chosen = app_.get_subcommands();
  if (chosen.empty()) {
    const auto rest = app_.remaining();
    const std::string given = rest.empty() ? "" : rest.front();
    throw BadInput("unknown command '" + given + "'" + did_you_mean(given, command_names(&app_)) +
                   "; see engine --help");
  }
  const CLI::App* command = chosen.front();
  const std::string name = "engine " + command->get_name(), see = "; see " + name + " --help";
  std::string what = error.what();
  const std::string option = what.substr(0, what.find(':'));
  if (dynamic_cast<const CLI::ExtrasError*>(&error)) {
    const std::string extra = command->remaining().empty() ? what : command->remaining().front();
    if (extra.rfind('-', 0) == 0)
      throw BadInput(name + ": unknown option '" + extra + "'" + did_you_mean(extra, option_names(command)) + see);
    throw BadInput(name + ": unexpected argument '" + extra + "'" + see);
  }
  if (dynamic_cast<const CLI::ArgumentMismatch*>(&error))
    throw BadInput(name + ": option '" + option + "' needs a value");
  // A validator's message ("must be an integer >= 1, got '0'") after the option's name.
  if (dynamic_cast<const CLI::ValidationError*>(&error)) throw BadInput(option + what.substr(option.size() + 1));
  throw BadInput(name + ": " + what + see);
}

CLI::Validator at_least(std::int64_t min) {
  return CLI::Validator(
      [min](std::string& text) -> std::string {
        std::size_t used = 0;
        long long value = 0;
        try {
          value = std::stoll(text, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (text.empty() || used != text.size() || value < min)
          return "must be an integer >= " + std::to_string(min) + ", got '" + text + "'";
        return {};
      },
      "", "at_least");
}

CLI::Option* add_plugin_path(CLI::App& command, std::vector<std::filesystem::path>& paths) {
  return command.add_option("--plugin-path", paths, "a plugin file or directory searched first")
      ->type_name("PATH")
      ->allow_extra_args(false)
      ->take_all();
}

CLI::Option* add_repeatable(CLI::App& command, const std::string& name, std::vector<std::string>& values,
                            const std::string& value_name, const std::string& help) {
  return command.add_option(name, values, help)->type_name(value_name)->allow_extra_args(false)->take_all();
}

CLI::Option* add_sets(CLI::App& command, std::vector<std::string>& sets) {
  return add_repeatable(command, "--set", sets, "TABLE.KEY=VALUE",
                        "override one config value; VALUE is TOML, or a bare string");
}

CLI::Option* add_count(CLI::App& command, const std::string& name, std::optional<std::int64_t>& value, std::int64_t min,
                       const std::string& value_name, const std::string& help) {
  const auto set = [&value](const std::int64_t& v) { value = v; };
  return command.add_option_function<std::int64_t>(name, set, help)->type_name(value_name)->check(at_least(min));
}

}  // namespace rle::engine::cli
