// The kernels compiled per CPU level (rle/kernels/each_level.hpp): their vector code stays vector
// on every level, read from the plugins' disassembly, and the baseline's exact FMA equals the
// instruction bit for bit.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <functional>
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

}  // namespace

TEST_CASE("every vector level of the kernels holds packed fused multiply-adds, scalar ones only in the tails") {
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

TEST_CASE("the baseline level calls no fmaf: its fused multiply-adds are computed in its own vector code") {
  const std::string plugins = RLE_TEST_PLUGIN_DIR;
  for (const auto& [library, name] : {std::pair<std::string, std::string>{"rle_tqn.so", "tqn::baseline::attend("},
                                      {"rle_tqn.so", "tqn::baseline::attend_sequences("},
                                      {"rle_tqn.so", "tqn::baseline::feed_forward_backward("},
                                      {"rle_mlp.so", "rle::inference::baseline::gemm("}}) {
    INFO("kernel " << name << " in " << library);
    const auto functions = count_instructions(plugins + "/" + library, {name}, R"(\t(vfn?m(add|sub)|call.*<fmaf))");
    const auto conversions = count_instructions(plugins + "/" + library, {name}, R"(\tcvtpd2ps\s)");
    CHECK(functions.at(name) == 0);   // no FMA instruction, no call of libm's fmaf
    CHECK(conversions.at(name) > 0);  // the exact FMA's rounding back to float, two lanes at a time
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

TEST_CASE("the baseline's exact fma equals the FMA instruction bit for bit, flush-to-zero or not") {
  std::mt19937_64 random(1);
  std::uniform_real_distribution<float> unit(1.0f, 2.0f);
  auto sign = [&] { return (random() & 1) ? 1.0f : -1.0f; };
  const std::size_t n = (1u << 18) + 15;  // the last 15 through the scalar tail
  std::vector<float> a(n), b(n), c(n);
  struct Inputs {
    const char* name;
    std::function<void(std::size_t)> make;
  };
  const std::vector<Inputs> inputs{
      {"any bit patterns (NaN, infinities and subnormals included)",
       [&](std::size_t i) {
         a[i] = std::bit_cast<float>(static_cast<std::uint32_t>(random()));
         b[i] = std::bit_cast<float>(static_cast<std::uint32_t>(random()));
         c[i] = std::bit_cast<float>(static_cast<std::uint32_t>(random()));
       }},
      {"a b near half an ulp of c: double sums rounded onto float midpoints",
       [&](std::size_t i) {
         c[i] = sign() * std::ldexp(unit(random), static_cast<int>(random() % 40) - 20);
         a[i] = sign() * unit(random);
         b[i] = static_cast<float>(std::ldexp(1.0, std::ilogb(c[i]) - 24) * sign() / a[i]);
       }},
      {"results near and below the smallest normal float",
       [&](std::size_t i) {
         a[i] = sign() * std::ldexp(unit(random), -63 - static_cast<int>(random() % 4));
         b[i] = sign() * std::ldexp(unit(random), -63);
         c[i] = sign() * std::ldexp(unit(random), -126 - static_cast<int>(random() % 3));
       }},
      {"cancellation: c = -a b rounded",
       [&](std::size_t i) {
         a[i] = sign() * std::ldexp(unit(random), static_cast<int>(random() % 20) - 10);
         b[i] = sign() * unit(random);
         c[i] = -a[i] * b[i];
       }},
  };
  const int reference = rle::simd::cpu_level();
  for (const auto& input : inputs)
    for (const bool flush : {false, true}) {
      CAPTURE(input.name);
      CAPTURE(flush);
      for (std::size_t i = 0; i < n; ++i) input.make(i);
      const unsigned csr = _mm_getcsr();
      if (flush) _mm_setcsr(csr | 0x8040);  // flush-to-zero and denormals-are-zero, as around network work
      const auto emulated = fma_at(1, a, b, c);
      // The instruction where the CPU has it, else glibc's correctly rounded fmaf (without flushing).
      std::vector<float> expected(n);
      if (reference >= 3) expected = fma_at(reference, a, b, c);
      else
        for (std::size_t i = 0; i < n; ++i) expected[i] = std::fmaf(a[i], b[i], c[i]);
      _mm_setcsr(csr);
      if (reference < 3 && flush) continue;
      std::size_t differing = 0;
      for (std::size_t i = 0; i < n; ++i) differing += !same(emulated[i], expected[i]);
      CHECK(differing == 0);
    }
}
#endif
