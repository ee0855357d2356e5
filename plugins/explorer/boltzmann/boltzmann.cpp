// Boltzmann (softmax) exploration: action a with probability exp(Q_a / T) / sum_b exp(Q_b / T),
// the temperature T on epsilon's schedule (../schedule.hpp): high T is uniform, T -> 0 greedy.
#include <algorithm>
#include <cmath>
#include <vector>

#include "../schedule.hpp"
#include "rle/explorer.hpp"

namespace {

class Boltzmann final : public rle::Explorer {
 public:
  static rle::Keys keys() {
    auto keys = rle::explore::schedule_keys("temperature", 1.0, 0.01, 0.1, 1e9);
    for (auto& key : keys)
      if (key.name().starts_with("exploration_initial") || key.name().starts_with("exploration_final"))
        key.greater_than(0);
    return keys;
  }

  Boltzmann(const rle::ConfigView& config, const rle::ExplorerContext& context)
      : temperature_(config, "temperature", context.total_timesteps) {}

  double value(std::int64_t step) const override { return temperature_.at(step); }
  std::string_view value_name() const override { return "temperature"; }

  // The probabilities in double, from the largest Q down (exp of a non-positive number cannot
  // overflow), and one uniform draw against their running sum.
  std::int64_t act(const rle::QValues& q_values, std::int64_t step, rle::Generator& rng) override {
    const auto q = q_values();
    const double t = value(step), top = *std::max_element(q.begin(), q.end());
    std::vector<double> weights(q.size());
    double sum = 0;
    for (std::size_t a = 0; a < q.size(); ++a) sum += weights[a] = std::exp((q[a] - top) / t);
    const double u = rng.random() * sum;
    double running = 0;
    for (std::size_t a = 0; a < q.size(); ++a)
      if (u < (running += weights[a])) return static_cast<std::int64_t>(a);
    return static_cast<std::int64_t>(q.size()) - 1;  // u within rounding of the sum
  }

 private:
  rle::explore::Schedule temperature_;
};

}  // namespace

RLE_PLUGIN("boltzmann", "1.0.0",
           rle::explorer<Boltzmann>("boltzmann", "1.0.0",
                                    "softmax exploration over Q / temperature, on a decaying schedule"))
