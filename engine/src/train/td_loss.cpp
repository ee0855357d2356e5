#include "train/td_loss.hpp"

#include <torch/csrc/autograd/custom_function.h>
#include <torch/torch.h>

namespace rle::engine {
namespace {

class TdLoss : public torch::autograd::Function<TdLoss> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& q_all,
                               const torch::Tensor& predicted, const torch::Tensor& actions,
                               const torch::Tensor& td_target, const torch::Tensor& weights, bool huber) {
    const auto diff = predicted - td_target;
    const auto elementwise = huber ? torch::smooth_l1_loss(predicted, td_target, torch::Reduction::None) : diff.pow(2);
    ctx->save_for_backward({diff, actions, weights});
    ctx->saved_data["huber"] = huber;
    ctx->saved_data["n_actions"] = q_all.size(1);
    return (weights * elementwise).mean();
  }

  // LibTorch's chain, op by op: mean's backward g / B; mul's, (g / B) w_i; pow's, that times
  // 2 x_i (x = predicted - y); smooth_l1's, -g, g or x g beyond -1, beyond 1 or between;
  // gather's, scattered into zeros.
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto& diff = saved[0];
    const auto B = diff.size(0);
    const bool huber = ctx->saved_data["huber"].toBool();
    const auto g = (grads[0].expand({B}) / B).contiguous(), w = saved[2].contiguous(), x = diff.contiguous();
    const auto a = saved[1].contiguous();
    auto d_q = torch::zeros({B, ctx->saved_data["n_actions"].toInt()}, diff.options());
    const float *pg = g.data_ptr<float>(), *pw = w.data_ptr<float>(), *px = x.data_ptr<float>();
    const std::int64_t* pa = a.data_ptr<std::int64_t>();
    float* pd = d_q.data_ptr<float>();
    for (std::int64_t i = 0; i < B; ++i) {
      const float gw = pg[i] * pw[i];
      const float d = !huber ? gw * (2.0f * px[i]) : px[i] <= -1.0f ? -gw : px[i] >= 1.0f ? gw : px[i] * gw;
      pd[i * d_q.size(1) + pa[i]] = d;
    }
    return {d_q, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

at::Tensor td_loss(const at::Tensor& q_all, const at::Tensor& predicted, const at::Tensor& actions,
                   const at::Tensor& td_target, const at::Tensor& weights, bool huber) {
  return TdLoss::apply(q_all, predicted, actions, td_target, weights, huber);
}

}  // namespace rle::engine
