# A plugin built out of tree against an installed rle SDK:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=/path/to/rle/prefix && cmake --build build
#   engine run my_env.toml --plugin-path build
cmake_minimum_required(VERSION 3.25)
project(my_rle_plugin LANGUAGES CXX)

find_package(rle 0.2 REQUIRED)
rle_add_plugin(NAME my_env SOURCES my_env.cpp)
