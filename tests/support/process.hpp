// Running the real `engine` binary and capturing what it says.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "temp_dir.hpp"

namespace rle::test {

struct Result {
  int code = -1;
  std::string out, err;
  // stderr as lines, without the trailing newline.
  std::vector<std::string> err_lines() const {
    std::vector<std::string> lines;
    std::size_t start = 0;
    while (start < err.size()) {
      auto end = err.find('\n', start);
      if (end == std::string::npos) end = err.size();
      lines.push_back(err.substr(start, end - start));
      start = end + 1;
    }
    return lines;
  }
};

inline std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Runs ENGINE with `args` (no shell interpretation of the arguments), stdin closed. With
// `signal_after`, sends `signal` (a kill(1) name such as INT, TERM or KILL) that many seconds in.
inline Result run_engine(const std::vector<std::string>& args, const std::string& env = "", double signal_after = 0,
                         const std::string& signal = "INT") {
  TempDir capture;
  std::string command = env + " " + shell_quote(RLE_TEST_ENGINE);
  for (const auto& a : args) command += " " + shell_quote(a);
  command += " </dev/null >" + shell_quote((capture / "out").string()) + " 2>" + shell_quote((capture / "err").string());
  if (signal_after > 0)
    command = "( " + command + " ) & pid=$!; sleep " + std::to_string(signal_after) + "; kill -" + signal +
              " $pid 2>/dev/null; wait $pid; exit $?";
  const int status = std::system(("sh -c " + shell_quote(command)).c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(capture / "out");
  r.err = read_file(capture / "err");
  return r;
}

}  // namespace rle::test
