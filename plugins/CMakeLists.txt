rle_add_plugin(NAME cartpole SOURCES env/cartpole/cartpole.cpp)
rle_add_plugin(NAME acrobot SOURCES env/acrobot/acrobot.cpp)
rle_add_plugin(NAME mlp SOURCES network/mlp/mlp.cpp TORCH)
rle_add_plugin(NAME uniform SOURCES replay/uniform/uniform.cpp)
rle_add_plugin(NAME epsilon_greedy SOURCES explorer/epsilon_greedy/epsilon_greedy.cpp)
rle_add_plugin(NAME tqn SOURCES network/tqn/tqn.cpp TORCH)
# The fused attention's exp and selects vectorize only when the compiler may evaluate both sides
# of a float select; no code here reads FP exception flags, so results are the same.
target_compile_options(rle_tqn PRIVATE -fno-trapping-math)
find_package(box2d 2.4 REQUIRED)
rle_add_plugin(NAME lunar_lander SOURCES env/lunar_lander/lunar_lander.cpp LIBRARIES box2d::box2d)
