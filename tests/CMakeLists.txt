find_package(doctest REQUIRED)

# What the tests read that comes from outside rle is in data/ (data/README.md: where each came from).
set(RLE_DATA_DIR "${PROJECT_SOURCE_DIR}/data")
set(RLE_BAD_PLUGIN_DIR "${CMAKE_CURRENT_BINARY_DIR}/bad_plugins")

# Deliberately broken plugins, one per directory, for the loader's rejections.
foreach(bad wrong_abi wrong_fingerprint no_entry keys_throw)
  add_library(rle_${bad} MODULE plugins/${bad}.cpp)
  target_link_libraries(rle_${bad} PRIVATE rle::sdk)
  set_target_properties(rle_${bad} PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY "${RLE_BAD_PLUGIN_DIR}/${bad}")
  list(APPEND RLE_TEST_PLUGINS rle_${bad})
endforeach()

# A plugin written against SDK 0.1, naming its kinds by the deprecated RLE_KIND_* (on purpose, so
# without the warning), which must still build and load.
add_library(rle_sdk01_kinds MODULE plugins/sdk01_kinds.cpp)
target_link_libraries(rle_sdk01_kinds PRIVATE rle::sdk)
target_compile_options(rle_sdk01_kinds PRIVATE -Wno-deprecated-declarations)
set_target_properties(rle_sdk01_kinds PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY "${RLE_BAD_PLUGIN_DIR}/sdk01_kinds")
list(APPEND RLE_TEST_PLUGINS rle_sdk01_kinds)

# Plugins that misbehave on purpose, outside the engine's plugin directory.
set(RLE_HOSTILE_PLUGIN_DIR "${CMAKE_CURRENT_BINARY_DIR}/hostile_plugins")
add_library(rle_hostile MODULE plugins/hostile.cpp)
target_link_libraries(rle_hostile PRIVATE rle::sdk ${TORCH_LIBRARIES})
set_target_properties(rle_hostile PROPERTIES PREFIX "" LIBRARY_OUTPUT_DIRECTORY "${RLE_HOSTILE_PLUGIN_DIR}")
list(APPEND RLE_TEST_PLUGINS rle_hostile)

# The networks built for each CPU level alone (plugins/CMakeLists.txt) and unit_networks' bit-for-bit
# comparison of them with this CPU's level. tools/sanitize turns it off: comparing numbers needs no
# sanitizer, and these four builds are its longest compiles.
option(RLE_TEST_CPU_LEVELS "build the per-level networks and compare them in unit_networks" ON)
if(NOT RLE_TEST_CPU_LEVELS)
  set(RLE_LEVEL_PLUGINS "")
endif()

# LIBRARIES: what the test links instead of the whole engine library.
function(rle_test name)
  cmake_parse_arguments(T "" "LABEL;TIMEOUT" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT T_LIBRARIES)
    set(T_LIBRARIES rle_engine)
  endif()
  add_executable(${name} unit/main.cpp ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBRARIES} doctest::doctest)
  target_compile_definitions(${name} PRIVATE
    RLE_TEST_ENGINE="$<TARGET_FILE:engine>"
    RLE_TEST_PLUGIN_DIR="${RLE_PLUGIN_OUTPUT_DIR}"
    RLE_TEST_BAD_PLUGIN_DIR="${RLE_BAD_PLUGIN_DIR}"
    RLE_TEST_HOSTILE_PLUGIN_DIR="${RLE_HOSTILE_PLUGIN_DIR}"
    RLE_TEST_LEVEL_PLUGIN_DIR="${RLE_LEVEL_PLUGIN_DIR}"
    RLE_TEST_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs"
    RLE_TEST_REFERENCE_DIR="${RLE_DATA_DIR}/gymnasium"
    RLE_TEST_NETWORKS_DIR="${RLE_DATA_DIR}/networks"
    RLE_TEST_PAPER_DIR="${RLE_DATA_DIR}/paper"
    RLE_TEST_OWN_REFERENCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/parity/reference"
    RLE_TEST_PYTHON_DIR="${CMAKE_CURRENT_SOURCE_DIR}/python")
  add_dependencies(${name} engine plugins ${RLE_TEST_PLUGINS} ${RLE_LEVEL_PLUGINS})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABEL}" TIMEOUT ${T_TIMEOUT})
endfunction()

rle_test(unit_sdk LABEL unit TIMEOUT 60 SOURCES unit/test_random.cpp unit/test_config.cpp)
rle_test(unit_engine LABEL unit TIMEOUT 120 SOURCES unit/test_engine_config.cpp unit/test_components.cpp
  unit/test_rainbow_components.cpp unit/test_tensorboard.cpp unit/test_io.cpp)
# The statistics linked alone: that they build without LibTorch is part of the test.
rle_test(unit_statistics LABEL unit TIMEOUT 60 SOURCES unit/test_stats.cpp LIBRARIES rle_statistics rle_io)
rle_test(parity_classic_control LABEL parity TIMEOUT 120 SOURCES parity/test_classic_control.cpp)
rle_test(integration_cli LABEL integration TIMEOUT 600 SOURCES integration/test_cli.cpp)
rle_test(integration_runs LABEL integration TIMEOUT 900 SOURCES integration/test_runs.cpp)
rle_test(learning_cartpole LABEL learning TIMEOUT 1200 SOURCES integration/test_learning.cpp)
rle_test(learning_mountaincar LABEL learning TIMEOUT 1200 SOURCES integration/test_learning_mountaincar.cpp)

add_test(NAME integration_sdk_template
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/sdk_template.sh" "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}"
  "$<BOOL:${RLE_PYTHON}>")
set_tests_properties(integration_sdk_template PROPERTIES LABELS integration TIMEOUT 900)
# docs/plugins.md's tutorial, run from a clean directory against a scratch installed prefix.
add_test(NAME integration_tutorial
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/tutorial.sh" "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}")
set_tests_properties(integration_tutorial PROPERTIES LABELS integration TIMEOUT 600)
# A clone alone has everything the tests read: nothing outside the source and build trees.
add_test(NAME self_contained
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/self_contained.sh" "${PROJECT_SOURCE_DIR}" "${PROJECT_BINARY_DIR}")
set_tests_properties(self_contained PROPERTIES LABELS unit TIMEOUT 60)
# The C++ style (.clang-format) of the directories tools/format covers.
add_test(NAME format COMMAND "${PROJECT_SOURCE_DIR}/tools/format" --check)
set_tests_properties(format PROPERTIES LABELS format TIMEOUT 120)
add_test(NAME integration_lunar_physics
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/lunar_physics.sh" "${PROJECT_BINARY_DIR}" "${RLE_DATA_DIR}")
set_tests_properties(integration_lunar_physics PROPERTIES LABELS integration TIMEOUT 300)
add_test(NAME integration_reproduce
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/reproduce.sh" "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}")
set_tests_properties(integration_reproduce PROPERTIES LABELS integration TIMEOUT 900)
add_test(NAME integration_tools_run
  COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/tools_run.sh" "${PROJECT_BINARY_DIR}" "${PROJECT_SOURCE_DIR}")
set_tests_properties(integration_tools_run PROPERTIES LABELS integration TIMEOUT 300)
rle_test(unit_networks LABEL unit TIMEOUT 120 SOURCES unit/test_networks.cpp unit/test_optimizer.cpp unit/test_td_loss.cpp
  unit/test_block_cache.cpp unit/test_kernels.cpp unit/test_network_variants.cpp)
target_link_libraries(unit_networks PRIVATE ${TORCH_LIBRARIES})
target_compile_definitions(unit_networks PRIVATE RLE_TEST_UNIT_REFERENCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/unit/reference")
target_include_directories(unit_networks PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")  # unit/simd_probe.hpp, per CPU level
target_compile_definitions(unit_networks PRIVATE RLE_TEST_CPU_LEVELS=$<BOOL:${RLE_TEST_CPU_LEVELS}>)
target_compile_options(unit_networks PRIVATE -Wno-psabi)  # rle/kernels/simd.hpp's vectors, as in the plugins
# Frames against Gymnasium's own (tests/render/reference, recorded by its record.py), PNG and GIF.
find_package(GIF 5 REQUIRED)  # the test reads the GIFs back
rle_test(unit_render LABEL unit TIMEOUT 120 SOURCES render/test_render.cpp)
target_link_libraries(unit_render PRIVATE rle_render GIF::GIF)
target_compile_definitions(unit_render PRIVATE RLE_TEST_RENDER_REFERENCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}/render/reference")
rle_test(integration_render LABEL integration TIMEOUT 300 SOURCES render/test_render_commands.cpp)
target_link_libraries(integration_render PRIVATE rle_render GIF::GIF)
rle_test(parity_lunar_lander LABEL parity TIMEOUT 300 SOURCES parity/test_lunar_lander.cpp)
rle_test(integration_paper_configs LABEL integration TIMEOUT 600 SOURCES integration/test_paper_configs.cpp)
rle_test(integration_reliability LABEL integration TIMEOUT 900 SOURCES integration/test_reliability.cpp LIBRARIES rle_io)
rle_test(integration_check LABEL integration TIMEOUT 1800 SOURCES integration/test_check.cpp)
rle_test(integration_resume LABEL integration TIMEOUT 900 SOURCES integration/test_resume.cpp)
rle_test(integration_run_lock LABEL integration TIMEOUT 600 SOURCES integration/test_run_lock.cpp)
rle_test(integration_sweep LABEL integration TIMEOUT 900 SOURCES integration/test_sweep.cpp)
rle_test(integration_study LABEL integration TIMEOUT 900 SOURCES integration/test_study.cpp)
# A real single-node SLURM cluster on loopback (tools/slurm-ci.sh; installs its packages as root).
add_test(NAME integration_slurm_sweep COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/slurm_sweep.sh"
  "$<TARGET_FILE:engine>" "${PROJECT_SOURCE_DIR}/configs")
set_tests_properties(integration_slurm_sweep PROPERTIES LABELS integration TIMEOUT 300)
rle_test(integration_report LABEL integration TIMEOUT 600 SOURCES integration/test_report.cpp)
# Every command line of README.md and docs/ is one the engine takes (its command and options).
add_test(NAME docs_command_lines COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/doc_commands.py"
  "$<TARGET_FILE:engine>" "${PROJECT_SOURCE_DIR}")
set_tests_properties(docs_command_lines PROPERTIES LABELS integration TIMEOUT 120)
# tools/plot on a tiny sweep and on the paper's logs (installs python3-matplotlib as root if missing).
add_test(NAME integration_plot_figures COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/integration/plot_figures.sh"
  "$<TARGET_FILE:engine>" "${PROJECT_SOURCE_DIR}/configs" "${RLE_DATA_DIR}" "${PROJECT_SOURCE_DIR}/tools/plot")
set_tests_properties(integration_plot_figures PROPERTIES LABELS integration TIMEOUT 600)

# The Python module through Debian's python3, from the build tree (tests/python).
if(RLE_PYTHON)
  add_test(NAME python_module COMMAND Python3::Interpreter -m unittest -v test_rle
    WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/python")
  set_tests_properties(python_module PROPERTIES LABELS python TIMEOUT 300 ENVIRONMENT
    "PYTHONPATH=${CMAKE_BINARY_DIR}/python;RLE_TEST_ENGINE=$<TARGET_FILE:engine>;RLE_TEST_REFERENCE_DIR=${RLE_DATA_DIR}/gymnasium;RLE_TEST_CONFIG_DIR=${PROJECT_SOURCE_DIR}/configs")
endif()

# Each TIMEOUT above is the test's budget in a release build; a slower build scales them all
# (tools/sanitize: its sanitized code runs several times slower).
set(RLE_TEST_TIMEOUT_SCALE 1 CACHE STRING "factor applied to every test's TIMEOUT")
get_property(rle_tests DIRECTORY PROPERTY TESTS)
foreach(test IN LISTS rle_tests)
  get_test_property(${test} TIMEOUT timeout)
  if(NOT timeout)
    message(FATAL_ERROR "test ${test} has no TIMEOUT")
  endif()
  math(EXPR timeout "${timeout} * ${RLE_TEST_TIMEOUT_SCALE}")
  set_tests_properties(${test} PROPERTIES TIMEOUT ${timeout})
endforeach()
