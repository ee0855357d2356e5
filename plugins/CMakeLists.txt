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
rle_add_plugin(NAME prioritized SOURCES replay/prioritized/prioritized.cpp)
rle_add_plugin(NAME epsilon_greedy SOURCES explorer/epsilon_greedy/epsilon_greedy.cpp)
rle_add_plugin(NAME boltzmann SOURCES explorer/boltzmann/boltzmann.cpp)
rle_add_plugin(NAME tqn SOURCES network/tqn/tqn.cpp TORCH)
# The fused attention's exp and selects vectorize only when the compiler may evaluate both sides
# of a float select; no code here reads FP exception flags, so results are the same.
target_compile_options(rle_tqn PRIVATE -fno-trapping-math)
# Sanitized builds (tools/sanitize, tools/fuzz): the kernels' register tiles (rle/kernels, the
# TQN's) are small arrays scoped inside loops, which AddressSanitizer's use-after-scope check
# poisons and unpoisons at every iteration: they stay on the stack, and a training step ran five
# times slower than with every other check. The networks go without that one check.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=[^ ]*address")
  foreach(network mlp tqn)
    target_compile_options(rle_${network} PRIVATE -fno-sanitize-address-use-after-scope)
  endforeach()
endif()
find_package(box2d 2.4 REQUIRED)
rle_add_plugin(NAME lunar_lander SOURCES env/lunar_lander/lunar_lander.cpp LIBRARIES box2d::box2d)

# The network plugins compiled for one CPU level alone, without the per-level dispatch
# (RLE_NO_CPU_CLONES: rle/kernels/each_level.hpp compiles the kernels once, for -march), into
# lib/rle/levels/LEVEL/: what a CPU of that level runs. unit_networks checks that they give the
# numbers of the level this CPU runs, bit for bit, and tools/bench/bench times them side by side.
set(RLE_LEVEL_PLUGIN_DIR "${CMAKE_BINARY_DIR}/lib/rle/levels")
foreach(level x86-64-v3 x86-64)
  foreach(plugin tqn mlp)
    set(target rle_${plugin}_${level})
    add_library(${target} MODULE EXCLUDE_FROM_ALL $<TARGET_PROPERTY:rle_${plugin},SOURCES>)
    target_link_libraries(${target} PRIVATE $<TARGET_PROPERTY:rle_${plugin},LINK_LIBRARIES>)
    target_include_directories(${target} PRIVATE $<TARGET_PROPERTY:rle_${plugin},INCLUDE_DIRECTORIES>)
    target_compile_features(${target} PRIVATE cxx_std_20)
    target_compile_options(${target} PRIVATE $<TARGET_PROPERTY:rle_${plugin},COMPILE_OPTIONS> -march=${level})
    target_compile_definitions(${target} PRIVATE RLE_NO_CPU_CLONES)
    target_link_options(${target} PRIVATE -Wl,--no-undefined)
    set_target_properties(${target} PROPERTIES PREFIX "" OUTPUT_NAME rle_${plugin} CXX_VISIBILITY_PRESET hidden
      VISIBILITY_INLINES_HIDDEN ON LIBRARY_OUTPUT_DIRECTORY "${RLE_LEVEL_PLUGIN_DIR}/${level}")
    list(APPEND RLE_LEVEL_PLUGINS ${target})
  endforeach()
endforeach()
set(RLE_LEVEL_PLUGINS ${RLE_LEVEL_PLUGINS} PARENT_SCOPE)
set(RLE_LEVEL_PLUGIN_DIR ${RLE_LEVEL_PLUGIN_DIR} PARENT_SCOPE)

# The python environment: the plugin, which links no Python, and its host, which needs CPython's
# symbols from the process (a Python process's own, or libpython made global by the plugin).
if(RLE_PYTHON)
  rle_add_plugin(NAME python SOURCES env/python/python.cpp LIBRARIES ${CMAKE_DL_LIBS})
  target_compile_definitions(rle_python PRIVATE
    RLE_LIBPYTHON="libpython${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}.so.1.0")
  add_library(rle_python_host MODULE env/python/host.cpp)
  target_link_libraries(rle_python_host PRIVATE rle::sdk pybind11::module)
  set_target_properties(rle_python_host PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden
    LIBRARY_OUTPUT_DIRECTORY "${RLE_PLUGIN_OUTPUT_DIR}/python" INSTALL_RPATH "$ORIGIN/../../..")
  install(TARGETS rle_python_host LIBRARY DESTINATION ${RLE_PLUGIN_INSTALL_DIR}/python)
  add_dependencies(rle_python rle_python_host)
endif()
