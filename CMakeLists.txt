cmake_minimum_required(VERSION 3.25)
project(rle VERSION 0.2.0 DESCRIPTION "a plugin-architecture reinforcement-learning engine" LANGUAGES CXX)
# Licensed under the Apache License 2.0 (LICENSE), installed with the package.

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# -ffp-contract=off: the environments are bit-exact ports of Gymnasium; an FMA would change bits.
add_compile_options(-Wall -Wextra -ffp-contract=off)
# GCC 12 reports false -Wrestrict positives inside std::string concatenation (GCC bug 105329);
# clang (tools/fuzz) has no such warning and would warn about the option.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# The build tree has the install tree's shape: bin/engine finds ../lib/rle/plugins either way.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/bin")
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/lib")
set(RLE_PLUGIN_OUTPUT_DIR "${CMAKE_BINARY_DIR}/lib/rle/plugins")
include(GNUInstallDirs)
set(RLE_PLUGIN_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/rle/plugins")

find_package(Torch REQUIRED)
find_package(fmt REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS filesystem)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 2.1 REQUIRED)

# The Python module (python/) and the python environment plugin: tools/sanitize leaves them out,
# sanitized code in python3 needs the sanitizer runtime preloaded.
option(RLE_PYTHON "build the Python module and the python environment plugin" ON)
if(RLE_PYTHON)
  # Debian's python3 (the one its python3-numpy serves), not another one first on PATH.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.10 CONFIG REQUIRED)
endif()

install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR})
add_subdirectory(sdk)
add_subdirectory(engine)
add_subdirectory(plugins)
if(RLE_PYTHON)
  add_subdirectory(python)
endif()
# Every plugin of this tree as one target: `cmake --build build --target engine plugins` (tools/run)
# builds what a run needs and no test (nor the per-CPU-level builds, which are not built by default).
get_directory_property(rle_plugin_targets DIRECTORY plugins BUILDSYSTEM_TARGETS)
add_custom_target(plugins)
foreach(target IN LISTS rle_plugin_targets)
  get_target_property(excluded ${target} EXCLUDE_FROM_ALL)
  if(NOT excluded)
    add_dependencies(plugins ${target})
  endif()
endforeach()

option(RLE_BUILD_TESTS "build the tests" ON)
if(RLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# libFuzzer targets (clang): tools/fuzz configures its own build tree with this on.
option(RLE_FUZZ "build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
if(RLE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

add_executable(bench_envs tools/bench/bench_envs.cpp)
target_link_libraries(bench_envs PRIVATE rle_engine)
add_executable(bench_networks tools/bench/bench_networks.cpp)
target_link_libraries(bench_networks PRIVATE rle_engine ${TORCH_LIBRARIES} fmt::fmt)
target_include_directories(bench_networks PRIVATE tools/bench)  # fma_peak.hpp, compiled per CPU level
target_compile_options(bench_networks PRIVATE -Wno-psabi)
add_executable(lunar_physics tools/lunar_physics/lunar_physics.cpp)
target_link_libraries(lunar_physics PRIVATE rle_engine fmt::fmt CLI11::CLI11)
