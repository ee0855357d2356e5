// Stopping on SIGINT or SIGTERM: the first signal asks a run (or a sweep) to checkpoint and stop at
// the end of its current step; a second one ends the process at once.
#pragma once

namespace rle::engine {

// Installs the handlers that record the first SIGINT or SIGTERM for stop_requested().
void install_stop_handlers();
// Records a stop request (async-signal-safe).
void request_stop(int signal) noexcept;
// The signal of a pending stop request, or 0.
int stop_requested() noexcept;
// Forgets it: a process that trains again after a stop (rle.run from Python).
void clear_stop_request() noexcept;

}  // namespace rle::engine
