// The kernels compiled per CPU level (rle/kernels/each_level.hpp): their vector code stays vector
// on every level, read from the plugins' disassembly; the vector levels' fma is the FMA instruction
// and the baseline's the product and the sum each rounded.
#include <doctest/doctest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <regex>
#include <string>
#include <vector>

#include <xmmintrin.h>

#define RLE_KERNELS_FILE "unit/simd_probe.hpp"
#include "rle/kernels/each_level.hpp"

namespace {

// For every function of `library` whose demangled name starts with one of `prefixes`: how many of
// its instructions match `instruction` (a regex of the line objdump prints), summed over its parts
// (GCC's .cold and .constprop clones).
std::map<std::string, int> count_instructions(const std::string& library, const std::vector<std::string>& prefixes,
                                              const std::string& instruction) {
  const std::string command = "objdump -d --no-show-raw-insn -C '" + library + "'";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(command.c_str(), "r"), pclose);
  REQUIRE(pipe);
  const std::regex function(R"(^[0-9a-f]+ <(.*)>:$)"), wanted(instruction);
  std::map<std::string, int> counts;
  for (const auto& prefix : prefixes) counts[prefix] = 0;
  int* current = nullptr;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe.get())) {
    std::string line(buffer);
    if (!line.empty() && line.back() == '\n') line.pop_back();
    std::smatch m;
    if (std::regex_match(line, m, function)) {
      current = nullptr;
      for (const auto& prefix : prefixes)
        if (m[1].str().starts_with(prefix)) current = &counts[prefix];
    } else if (current && std::regex_search(line, wanted)) {
      ++*current;
    }
  }
  return counts;
}

// Fused multiply-adds on vectors (..ps) and on one float (..ss).
const std::string packed_fma = R"(\tvfn?m(add|sub)[0-9]+ps\s)", scalar_fma = R"(\tvfn?m(add|sub)[0-9]+ss\s)";

// A hot kernel and the scalar instructions its loops' tails (one element at a time) may hold.
struct Kernel {
  std::string library, name;
  int scalar_bound;
};

// A sanitized build's kernels are its instrumented -O1 code, not what ships: their instructions
// are not the property these tests hold (tools/test runs them in the release build).
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

}  // namespace

TEST_CASE("every vector level of the kernels holds packed fused multiply-adds, scalar ones only in the tails" *
          doctest::skip(kSanitized)) {
  const std::string plugins = RLE_TEST_PLUGIN_DIR;
  const std::vector<Kernel> kernels{
      {"rle_tqn.so", "tqn::LEVEL::attend(", 300},         {"rle_tqn.so", "tqn::LEVEL::attend_backward(", 120},
      {"rle_tqn.so", "tqn::LEVEL::attend_sequences(", 8}, {"rle_tqn.so", "tqn::LEVEL::attend_sequences_backward(", 3},
      {"rle_tqn.so", "tqn::LEVEL::feed_forward(", 5},     {"rle_tqn.so", "tqn::LEVEL::feed_forward_backward(", 30},
      {"rle_tqn.so", "tqn::LEVEL::linear_small(", 5},     {"rle_tqn.so", "tqn::LEVEL::linear_backward_columns(", 12},
      {"rle_mlp.so", "rle::inference::LEVEL::gemm(", 17},
  };
  for (const std::string library : {"rle_tqn.so", "rle_mlp.so"})
    for (const std::string level : {"v4", "v3"}) {
      std::vector<std::string> names;
      for (const auto& k : kernels)
        if (k.library == library) names.push_back(std::regex_replace(k.name, std::regex("LEVEL"), level));
      const auto packed = count_instructions(plugins + "/" + library, names, packed_fma);
      const auto scalar = count_instructions(plugins + "/" + library, names, scalar_fma);
      for (const auto& k : kernels) {
        if (k.library != library) continue;
        const std::string name = std::regex_replace(k.name, std::regex("LEVEL"), level);
        INFO("kernel " << name << " in " << library);
        MESSAGE(name << ": " << packed.at(name) << " packed, " << scalar.at(name) << " scalar fused multiply-adds");
        CHECK(packed.at(name) > 0);
        CHECK(scalar.at(name) <= k.scalar_bound);
      }
    }
}

TEST_CASE("the baseline level calls no fmaf: its multiply-adds are packed SSE multiplies and adds" *
          doctest::skip(kSanitized)) {
  const std::string plugins = RLE_TEST_PLUGIN_DIR;
  for (const auto& [library, name] : {std::pair<std::string, std::string>{"rle_tqn.so", "tqn::baseline::attend("},
                                      {"rle_tqn.so", "tqn::baseline::attend_sequences("},
                                      {"rle_tqn.so", "tqn::baseline::feed_forward_backward("},
                                      {"rle_mlp.so", "rle::inference::baseline::gemm("}}) {
    INFO("kernel " << name << " in " << library);
    const auto functions = count_instructions(plugins + "/" + library, {name}, R"(\t(vfn?m(add|sub)|call.*<fmaf))");
    const auto products = count_instructions(plugins + "/" + library, {name}, R"(\tmulps\s)");
    CHECK(functions.at(name) == 0);  // no FMA instruction, no call of libm's fmaf
    CHECK(products.at(name) > 0);    // four lanes at a time
  }
}

#if RLE_SIMD_LEVELS
namespace {

std::vector<float> fma_at(int level, const std::vector<float>& a, const std::vector<float>& b,
                          const std::vector<float>& c) {
  std::vector<float> out(a.size());
  const auto n = static_cast<std::int64_t>(a.size());
  if (level == 4) simd_probe::v4::fma_each(a.data(), b.data(), c.data(), out.data(), n);
  else if (level == 3) simd_probe::v3::fma_each(a.data(), b.data(), c.data(), out.data(), n);
  else simd_probe::baseline::fma_each(a.data(), b.data(), c.data(), out.data(), n);
  return out;
}

bool same(float x, float y) {  // bit for bit; any NaN for a NaN (payloads depend on operand order)
  return std::bit_cast<std::uint32_t>(x) == std::bit_cast<std::uint32_t>(y) || (std::isnan(x) && std::isnan(y));
}

}  // namespace

TEST_CASE("fma is the FMA instruction on the vector levels, and on the baseline the product and the sum each rounded") {
  std::mt19937_64 random(1);
  const std::size_t n = (1u << 16) + 15;  // the last 15 through the scalar tail
  std::vector<float> a(n), b(n), c(n);
  // Any bit patterns (NaN, infinities and subnormals included), then c = -a b rounded, where the
  // two differ most (the fused form gives the product's rounding error).
  for (const bool cancel : {false, true})
    for (const bool flush : {false, true}) {
      CAPTURE(cancel);
      CAPTURE(flush);
      for (std::size_t i = 0; i < n; ++i) {
        a[i] = std::bit_cast<float>(static_cast<std::uint32_t>(random()));
        b[i] = std::bit_cast<float>(static_cast<std::uint32_t>(random()));
        c[i] = cancel ? -(a[i] * b[i]) : std::bit_cast<float>(static_cast<std::uint32_t>(random()));
      }
      const unsigned csr = _mm_getcsr();
      if (flush) _mm_setcsr(csr | 0x8040);  // flush-to-zero and denormals-are-zero, as around network work
      std::vector<float> separate(n), fused(n);
      for (std::size_t i = 0; i < n; ++i) {
        volatile float product = a[i] * b[i];  // rounded here: no contraction into an FMA
        separate[i] = product + c[i];
      }
      const auto baseline = fma_at(1, a, b, c);
      const bool has_fma = rle::simd::cpu_level() >= 3;
      if (has_fma) fused = fma_at(rle::simd::cpu_level(), a, b, c);
      _mm_setcsr(csr);
      std::size_t baseline_differing = 0, fused_differing = 0;
      for (std::size_t i = 0; i < n; ++i) {
        baseline_differing += !same(baseline[i], separate[i]);
        if (has_fma && !flush) fused_differing += !same(fused[i], std::fmaf(a[i], b[i], c[i]));
      }
      CHECK(baseline_differing == 0);
      CHECK(fused_differing == 0);
    }
}
#endif
