// A plan's components, built through the plugin boundary and checked before anything uses them:
// the one way the engine (runs, evaluations, exports, `engine check`) makes a plugin's object.
// Whatever a factory throws, or a factory that returns nothing, is BadInput naming the plugin; a
// ConfigError goes on as it is, for the caller to locate at its value in the config.
#pragma once

#include <memory>

#include "rle/environment.hpp"
#include "rle/explorer.hpp"
#include "rle/replay.hpp"
#include "setup/config.hpp"

namespace rle {
class QNetwork;
struct NetworkContext;
}  // namespace rle

namespace rle::engine {

// The number of the network's parameters (its learned values).
std::int64_t parameter_count(QNetwork& network);

// With its spec checked (spec_violation).
std::unique_ptr<Environment> make_environment(const Plan& plan);
// For the spec's observation size and action count; BadInput if it has no parameters.
std::shared_ptr<QNetwork> make_network(const Plan& plan, const EnvSpec& spec);
std::shared_ptr<QNetwork> make_network(const Plan& plan);  // builds the environment to read its spec
std::unique_ptr<ReplayBuffer> make_replay(const Plan& plan, const ReplayContext& context);
// With its schedule's value name checked (value_name_violation).
std::unique_ptr<Explorer> make_explorer(const Plan& plan, const ExplorerContext& context);

}  // namespace rle::engine
