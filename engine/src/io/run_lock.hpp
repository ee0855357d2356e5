// The one writer of a run directory: an exclusive flock(2) on RUN_DIR/run.lock, which the kernel
// releases when the holder ends, however it ends (kill -9 included). engine run (fresh, --resume,
// --overwrite), eval and import hold it while they write; a second writer is refused at once,
// naming the directory and the holder's PID. Readers (report, table) never take it.
#pragma once

#include <filesystem>
#include <optional>

namespace rle::engine {

class RunLock {
 public:
  // Takes the lock of an existing directory (creating its lock file if needed); BadInput if another
  // process holds it.
  explicit RunLock(const std::filesystem::path& run_dir);
  ~RunLock();
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;

  // The PID of the process holding the directory's lock, if one does (a sweep skips such runs).
  static std::optional<long> holder(const std::filesystem::path& run_dir);

 private:
  int fd_;
};

}  // namespace rle::engine
