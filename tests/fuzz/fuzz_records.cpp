// libFuzzer target: bytes as one of the files `report`, `table`, `study` and `sweep` read back: a
// run's summary.json and CSV records (io/run_files.hpp's rows), the paper's logs, and a launch's
// manifest.json, each through the engine's one reader of it.
//
// Input layout: byte 0 (modulo 8) picks the file, the rest is its bytes:
//   0 summary.json   1 episodes.csv   2 updates.csv   3 evals.csv   4 eval_final.csv
//   5 trace_best.csv   6 the paper's ENV_NET_episodes.csv   7 manifest.json
//
// Read or refused as bad input (an rle::Error: exit 2, one line) is the only way an input may end;
// any other exception is a finding, as is a crash or a sanitizer report. What is read must be what
// the engine would write: written back (summary_json, csv_text) and read again, it is the same.
#include <cstdint>
#include <string>
#include <vector>

#include "experiments/launch.hpp"
#include "fuzz_support.hpp"
#include "io/run_files.hpp"
#include "io/table.hpp"

namespace fs = std::filesystem;
using namespace rle;
using namespace rle::engine;

namespace {

constexpr const char* kTarget = "fuzz_records";

fs::path file(const std::string& name, std::string_view bytes) {
  const fs::path path = fuzz::workdir(kTarget) / name;
  fuzz::write_file(path, bytes);
  return path;
}

void same_when_written_back(const std::string& what, const std::string& first, const std::string& second) {
  if (first != second)
    fuzz::finding(kTarget, what + " read back is not what was read\n--- first:\n" + first + "--- second:\n" + second);
}

void summary(std::string_view bytes) {
  Summary s;
  try {
    s = read_summary(file("summary.json", bytes));
  } catch (const Error&) {
    return;
  }
  const std::string written = summary_json(s);
  same_when_written_back("summary.json", written, summary_json(read_summary(file("again.json", written))));
}

// `named`: the file-named column's name (updates.csv's explorer value).
template <class Row>
void rows(const std::string& name, std::string_view bytes, std::string_view named = {}) {
  std::vector<Row> read;
  try {
    read = read_rows<Row>(file(name, bytes));
  } catch (const Error&) {
    return;
  }
  const std::string written = csv_text(read, named);
  same_when_written_back(name, written, csv_text(read_rows<Row>(file("again.csv", written)), named));
}

void read(int kind, std::string_view bytes) {
  switch (kind) {
    case 0: return summary(bytes);
    case 1: return rows<EpisodeRow>("episodes.csv", bytes);
    case 2: return rows<UpdateRow>("updates.csv", bytes, "epsilon");
    case 3: return rows<EvaluationRow>("evals.csv", bytes);
    case 4: return rows<EvalEpisodeRow>("eval_final.csv", bytes);
    case 5: return rows<TraceRow>("trace_best.csv", bytes);
    case 6: return rows<PaperEpisodeRow>("CartPole-v1_DQN_episodes.csv", bytes);
    default: (void)read_manifest_starts(file("manifest.json", bytes));
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return -1;
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  fuzz::expect_read_or_refused(kTarget, [&] { read(data[0] % 8, bytes); });
  return 0;
}
