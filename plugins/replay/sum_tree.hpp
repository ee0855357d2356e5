// A sum tree over `capacity` non-negative priorities (Schaul et al. 2016, appendix B.2.1): each
// inner node holds its children's sum, so the total is the root and the leaf at which the
// running sum passes u is found in log2(capacity) steps. Sums are in double and a node is always
// its children's sum, so the tree is a function of its leaves: rebuilding from them (a
// checkpoint's load) gives the same sums bit for bit.
#pragma once

#include <cstdint>
#include <vector>

namespace rle::buffers {

class SumTree {
 public:
  explicit SumTree(std::int64_t capacity) : leaves_(1) {
    while (leaves_ < capacity) leaves_ *= 2;
    nodes_.assign(static_cast<std::size_t>(2 * leaves_), 0.0);
  }

  void set(std::int64_t i, double priority) {
    auto node = static_cast<std::size_t>(leaves_ + i);
    nodes_[node] = priority;
    for (node /= 2; node >= 1; node /= 2) nodes_[node] = nodes_[2 * node] + nodes_[2 * node + 1];
  }
  double get(std::int64_t i) const { return nodes_[static_cast<std::size_t>(leaves_ + i)]; }
  double total() const { return nodes_[1]; }

  // The leaf i whose prefix sum interval [sum_{j < i}, sum_{j <= i}) holds u, for u in
  // [0, total()); a u at or past the total (rounding) gives the last leaf with a priority.
  std::int64_t find(double u) const {
    std::size_t node = 1;
    while (node < static_cast<std::size_t>(leaves_)) {
      const double left = nodes_[2 * node];
      if (u < left || nodes_[2 * node + 1] == 0) {
        node = 2 * node;
      } else {
        u -= left;
        node = 2 * node + 1;
      }
    }
    return static_cast<std::int64_t>(node) - leaves_;
  }

  std::vector<double> leaves(std::int64_t count) const {
    return {nodes_.begin() + leaves_, nodes_.begin() + leaves_ + count};
  }

 private:
  std::int64_t leaves_;
  std::vector<double> nodes_;
};

}  // namespace rle::buffers
