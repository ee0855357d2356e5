# Four plugins built out of tree against an installed rle SDK, one of each kind, each checked by
# `engine check` as a CTest test:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/path/to/rle/prefix && cmake --build build && ctest --test-dir build
#   engine run my_env.toml --plugin-path build
cmake_minimum_required(VERSION 3.25)
project(my_rle_plugins LANGUAGES CXX)

find_package(rle 0.2 REQUIRED)
enable_testing()

rle_add_plugin(NAME my_env SOURCES my_env.cpp)
rle_add_plugin(NAME my_network SOURCES my_network.cpp TORCH)  # TORCH: networks are LibTorch modules
rle_add_plugin(NAME my_replay SOURCES my_replay.cpp)
rle_add_plugin(NAME my_explorer SOURCES my_explorer.cpp)

foreach(name my_env my_network my_replay my_explorer)
  rle_add_plugin_test(NAME ${name} CONFIG ${name}.toml)
endforeach()
