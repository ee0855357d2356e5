#include "runtime/blas.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <string_view>

namespace rle::engine {
namespace {

using Text = char* (*)();

Text openblas(const char* symbol) { return reinterpret_cast<Text>(dlsym(RTLD_DEFAULT, symbol)); }

}  // namespace

void select_blas_kernels(char** argv) {
  if (std::getenv("OPENBLAS_CORETYPE")) return;
  const Text corename = openblas("openblas_get_corename");
  if (!corename) return;
  __builtin_cpu_init();
  const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                      __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
  const std::string_view core = corename();
  if (!avx512 || core == "SkylakeX" || core == "Cooperlake" || core == "SapphireRapids") return;
  setenv("OPENBLAS_CORETYPE", "SKYLAKEX", 1);
  execv("/proc/self/exe", argv);
  unsetenv("OPENBLAS_CORETYPE");  // exec failed: go on with the kernels already chosen
}

std::string blas_description() {
  const Text config = openblas("openblas_get_config"), corename = openblas("openblas_get_corename");
  if (!config || !corename) return "not OpenBLAS";
  return std::string(config()) + " (" + corename() + " kernels)";
}

}  // namespace rle::engine
