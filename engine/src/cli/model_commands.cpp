// engine export, engine import: a run's model as a named-tensor JSON state dict and back.
#include <filesystem>
#include <iostream>
#include <memory>

#include "cli/commands.hpp"
#include "contracts/components.hpp"
#include "errors.hpp"
#include "io/files.hpp"
#include "io/run_files.hpp"
#include "io/run_lock.hpp"
#include "runtime/threads.hpp"
#include "setup/load.hpp"
#include "train/model_io.hpp"

namespace fs = std::filesystem;

namespace rle::engine::cli {
namespace {

struct ExportOptions {
  std::vector<std::string> run_dir;
  std::string model = "final";
  std::optional<std::string> out;
  std::vector<fs::path> plugin_paths;
};

int export_model(const ExportOptions& o) {
  if (o.run_dir.size() != 1) throw BadInput("engine export: expected one RUN_DIR; see engine export --help");
  configure_torch(1);
  const fs::path run_dir = o.run_dir[0];
  auto network = make_network(load_run_setup(run_dir, o.plugin_paths).plan);
  load_model(*network, RunFiles(run_dir).model(o.model));
  const std::string json = state_dict_json(*network);
  if (o.out) write_file_atomic(*o.out, json);
  else std::cout << json;
  return 0;
}

struct ImportOptions {
  std::vector<std::string> arguments;  // RUN_DIR STATE_DICT.json
  std::string model = "imported";
  bool overwrite = false;
  std::vector<fs::path> plugin_paths;
};

int import_model(const ImportOptions& o) {
  if (o.arguments.size() != 2)
    throw BadInput("engine import: expected RUN_DIR and STATE_DICT.json; see engine import --help");
  configure_torch(1);
  const fs::path run_dir = o.arguments[0], source = o.arguments[1];
  const RunLock lock(run_dir);
  const fs::path target = RunFiles(run_dir).model(o.model);
  if (fs::exists(target) && !o.overwrite)
    throw BadInput(target.string() + " already exists (use --overwrite or another --model)");
  auto network = make_network(load_run_setup(run_dir, o.plugin_paths).plan);
  import_state_dict(*network, read_file(source), source.string());
  save_model(*network, target);
  std::cout << target.string() << "\n";
  return 0;
}

}  // namespace

void add_model_commands(CommandLine& cli) {
  auto e = std::make_shared<ExportOptions>();
  CLI::App& export_command =
      cli.add("export", "write a run's model as a named-tensor JSON state dict (PyTorch names)",
              R"(Writes the run's model as JSON: {"n_parameters": N, "state_dict": {NAME: {"shape": [...],
"values": [...]}}}, PyTorch parameter names and row-major float32 values in round-trip
precision. In Python: net.load_state_dict({k: torch.tensor(v["values"]).view(v["shape"])
for k, v in json.load(f)["state_dict"].items()}).)",
              e, export_model);
  add_positionals(export_command, e->run_dir, "RUN_DIR");
  export_command.add_option("--model", e->model, "best, final or any model_NAME.pt of the run")
      ->type_name("NAME")
      ->capture_default_str();
  export_command.add_option("--out", e->out, "write there instead of stdout")->type_name("FILE");
  add_plugin_path(export_command, e->plugin_paths);

  auto i = std::make_shared<ImportOptions>();
  CLI::App& import_command =
      cli.add("import", "load a named-tensor JSON state dict into a model file of the run",
              R"(Loads a named-tensor JSON state dict (the form `engine export` writes, e.g. from PyTorch) into the
run's network, checking every name and shape, and saves it as RUN_DIR/model_NAME.pt.)",
              i, import_model);
  add_positionals(import_command, i->arguments, "RUN_DIR STATE_DICT.json");
  import_command.add_option("--model", i->model, "the model file to write")->type_name("NAME")->capture_default_str();
  import_command.add_flag("--overwrite", i->overwrite, "replace an existing model file");
  add_plugin_path(import_command, i->plugin_paths);
}

}  // namespace rle::engine::cli
