// The engine's TD-loss node against the LibTorch ops it replaces: the same loss and the same
// gradient, bit for bit.
#include "../support/torch_doctest.hpp"

#include "train/td_loss.hpp"

TEST_CASE("td_loss gives LibTorch's loss and gradient bit for bit: squared error and Huber, weighted or not") {
  torch::manual_seed(11);
  for (const bool huber : {false, true})
    for (const std::int64_t B : {128, 37})
      for (const bool weighted : {false, true})
        for (const double upstream : {1.0, 0.3}) {
          CAPTURE(huber);
          CAPTURE(B);
          CAPTURE(weighted);
          CAPTURE(upstream);
          const auto q = torch::randn({B, 3}) * 2;
          const auto actions = torch::randint(3, {B, 1}, torch::kInt64);
          auto target = torch::randn({B}) * 2;
          target[0] = q[0][actions[0][0].item<std::int64_t>()] - 1;  // Huber's kink, or near it
          const auto weights = weighted ? torch::rand({B}) : torch::ones({B});

          const auto q_ref = q.clone().requires_grad_(true);
          const auto predicted_ref = q_ref.gather(1, actions).squeeze(1);
          const auto elementwise = huber ? torch::smooth_l1_loss(predicted_ref, target, torch::Reduction::None)
                                         : (predicted_ref - target).pow(2);
          const auto loss_ref = (weights * elementwise).mean();
          (loss_ref * upstream).backward();

          const auto q_ours = q.clone().requires_grad_(true);
          const auto loss = rle::engine::td_loss(q_ours, q_ours.detach().gather(1, actions).squeeze(1), actions, target,
                                                 weights, huber);
          (loss * upstream).backward();

          CHECK(torch::equal(loss, loss_ref));
          CHECK(torch::equal(q_ours.grad(), q_ref.grad()));
          CHECK(q_ours.grad().ne(0).sum().item<std::int64_t>() <= B);  // one entry per row, at its action
        }
}
