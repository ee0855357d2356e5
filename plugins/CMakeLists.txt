rle_add_plugin(NAME cartpole SOURCES env/cartpole/cartpole.cpp)
rle_add_plugin(NAME acrobot SOURCES env/acrobot/acrobot.cpp)
rle_add_plugin(NAME mountain_car SOURCES env/mountain_car/mountain_car.cpp)
rle_add_plugin(NAME mountain_car_continuous SOURCES env/mountain_car_continuous/mountain_car_continuous.cpp)
# GCC 12.2's SLP vectorizer turns the float32 rounding of the two state values into a pair of
# vector conversions (double -> float -> double) that the backend then drops altogether, so the
# state would stay float64 (caught by the parity test); the dynamics must round as Gymnasium does.
target_compile_options(rle_mountain_car_continuous PRIVATE -fno-tree-slp-vectorize)
rle_add_plugin(NAME pendulum SOURCES env/pendulum/pendulum.cpp)
rle_add_plugin(NAME mlp SOURCES network/mlp/mlp.cpp TORCH)
rle_add_plugin(NAME uniform SOURCES replay/uniform/uniform.cpp)
rle_add_plugin(NAME epsilon_greedy SOURCES explorer/epsilon_greedy/epsilon_greedy.cpp)
rle_add_plugin(NAME tqn SOURCES network/tqn/tqn.cpp TORCH)
# The fused attention's exp and selects vectorize only when the compiler may evaluate both sides
# of a float select; no code here reads FP exception flags, so results are the same.
target_compile_options(rle_tqn PRIVATE -fno-trapping-math)
find_package(box2d 2.4 REQUIRED)
rle_add_plugin(NAME lunar_lander SOURCES env/lunar_lander/lunar_lander.cpp LIBRARIES box2d::box2d)
