#include "runtime/stop.hpp"

#include <signal.h>

#include <atomic>

namespace rle::engine {
namespace {

std::atomic<int> g_stop_signal{0};

}  // namespace

void install_stop_handlers() {
  for (int signal : {SIGINT, SIGTERM}) {
    struct sigaction action {};
    action.sa_handler = [](int s) { request_stop(s); };
    action.sa_flags = SA_RESETHAND;  // the second signal takes the default action: the end
    sigemptyset(&action.sa_mask);
    sigaction(signal, &action, nullptr);
  }
}

void request_stop(int signal) noexcept { g_stop_signal.store(signal); }
int stop_requested() noexcept { return g_stop_signal.load(); }
void clear_stop_request() noexcept { g_stop_signal.store(0); }

}  // namespace rle::engine
