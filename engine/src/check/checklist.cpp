#include <ostream>

#include <fmt/format.h>

#include "check/check.hpp"
#include "rle/error.hpp"

namespace rle::engine {
namespace {

constexpr const char* kLabels[] = {"PASS", "WARN", "SKIP", "INFO", "FAIL"};

}  // namespace

void Checklist::check(std::string_view name, const std::function<Outcome()>& property, bool required) {
  Outcome outcome;
  if (blocked_) {
    outcome = {Verdict::skip, "an earlier required property failed"};
  } else {
    try {
      outcome = property();
    } catch (const ConfigError&) {
      throw;
    } catch (const std::exception& e) {
      outcome = {Verdict::fail, e.what()};
    } catch (...) {  // from a raw call past the boundary
      outcome = {Verdict::fail, "a plugin threw something that is not a std::exception"};
    }
  }
  if (required && outcome.verdict == Verdict::fail) blocked_ = true;
  ++counts_[static_cast<int>(outcome.verdict)];
  out_ << fmt::format("  {}  {}{}\n", kLabels[static_cast<int>(outcome.verdict)], name,
                      outcome.detail.empty() ? "" : ": " + outcome.detail);
  out_.flush();
}

std::string Checklist::summary() const {
  auto n = [&](Verdict v) { return counts_[static_cast<int>(v)]; };
  return fmt::format("{} passed, {} warned, {} skipped, {} failed", n(Verdict::pass), n(Verdict::warn),
                     n(Verdict::skip), n(Verdict::fail));
}

}  // namespace rle::engine
