// --resume with the newer parts of a run in use: the DQN family's plugins and greedy evaluations
// during training. Apart from integration_reliability so that tools/sanitize, which runs that
// one, stays within its time (these pass under the sanitizers too: tools/sanitize -L integration).
#include <doctest/doctest.h>

#include <csignal>

#include "../support/resume.hpp"

using rle::test::interrupted_twice;

TEST_CASE("--resume is byte-identical with the DQN family's plugins in use") {
  // prioritized 3-step replay, a dueling head of noisy layers, the greedy explorer, double DQN
  interrupted_twice("ablations/rainbow_dqn_acrobot_all", 3000, 0.3, 0.2, SIGINT, 130);
  interrupted_twice("ablations/rainbow_tqn_acrobot_all", 1500, 0.3, 0.2, SIGINT, 130);
  interrupted_twice("ablations/dqn_acrobot_boltzmann", 3000, 0.3, 0.2, SIGINT, 130);
}

TEST_CASE("--resume is byte-identical with greedy evaluations before and after the checkpoints") {
  // Every 700 steps: evaluations fall between the checkpoints (every 500) and on neither.
  interrupted_twice("dqn_cartpole", 12000, 0.7, 0.3, SIGINT, 130,
                    {"--set", "experiment.eval_freq=700", "--set", "experiment.eval_freq_episodes=2", "--set",
                     "agent.best_model=\"eval\""});
}
