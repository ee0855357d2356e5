// The engine's Adam and gradient clipping against LibTorch's torch::optim::Adam and
// torch::nn::utils::clip_grad_norm_.
#include "../support/torch_doctest.hpp"

#include <sstream>

#include "train/adam.hpp"

namespace {

std::vector<torch::Tensor> parameters(std::uint64_t seed) {
  torch::manual_seed(seed);
  std::vector<torch::Tensor> p = {torch::randn({256, 6}), torch::randn({256}), torch::randn({3, 256}),
                                  torch::randn({3})};
  for (auto& t : p) t.requires_grad_(true);
  return p;
}

// Random gradients; every third step large enough to be clipped.
void set_gradients(std::vector<torch::Tensor>& a, std::vector<torch::Tensor>& b, int step) {
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto g = torch::randn(a[i].sizes()) * (step % 3 == 0 ? 5.0 : 0.05);
    a[i].mutable_grad() = g.clone();
    b[i].mutable_grad() = g.clone();
  }
}

}  // namespace

TEST_CASE("the engine's Adam and gradient clipping compute what LibTorch's do, up to rounding") {
  auto ours = parameters(3), theirs = parameters(3);
  rle::engine::Adam adam(ours, 6.3e-4, 1e-8);
  torch::optim::Adam reference(theirs, torch::optim::AdamOptions(6.3e-4).eps(1e-8));
  double worst_norm = 0, worst_parameter = 0;
  torch::manual_seed(5);
  for (int step = 0; step < 600; ++step) {
    set_gradients(ours, theirs, step);
    const double norm = adam.clip_grad_norm(10.0);
    const double expected = torch::nn::utils::clip_grad_norm_(theirs, 10.0);
    worst_norm = std::max(worst_norm, std::abs(norm - expected) / expected);
    adam.step();
    reference.step();
    for (std::size_t i = 0; i < ours.size(); ++i)
      worst_parameter = std::max(worst_parameter, (ours[i] - theirs[i]).abs().max().item<double>());
  }
  MESSAGE("600 steps: gradient norm within " << worst_norm << " relative, parameters within " << worst_parameter);
  CHECK(worst_norm <= 1e-6);
  CHECK(worst_parameter <= 1e-6);  // parameters of size ~1
  const double moved = (ours[0] - parameters(3)[0]).abs().max().item<double>();
  MESSAGE("largest parameter change " << moved);
  CHECK(moved > 100 * worst_parameter);
}

TEST_CASE("the engine's Adam resumes exactly from its saved state") {
  auto a = parameters(7), b = parameters(7), twin = parameters(7);
  rle::engine::Adam first(a, 1e-3, 1e-8), second(b, 1e-3, 1e-8);
  torch::manual_seed(9);
  for (int step = 0; step < 20; ++step) {
    set_gradients(a, twin, step);
    first.step();
  }
  torch::serialize::OutputArchive out;
  first.save(out);
  std::ostringstream bytes;
  out.save_to(bytes);
  {
    torch::NoGradGuard no_grad;
    for (std::size_t i = 0; i < a.size(); ++i) b[i].copy_(a[i]);
  }
  torch::serialize::InputArchive in;
  std::istringstream stream(bytes.str());
  in.load_from(stream);
  second.load(in);
  for (int step = 0; step < 5; ++step) {
    set_gradients(a, b, step);
    first.step();
    second.step();
  }
  for (std::size_t i = 0; i < a.size(); ++i) CHECK(torch::equal(a[i], b[i]));

  rle::engine::Adam other({torch::zeros({3}, torch::requires_grad())}, 1e-3, 1e-8);
  std::istringstream again(bytes.str());
  torch::serialize::InputArchive wrong;
  wrong.load_from(again);
  CHECK_THROWS_WITH(other.load(wrong), "the optimizer state is for other parameters");
}
