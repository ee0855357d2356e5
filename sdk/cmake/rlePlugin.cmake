# rle_add_plugin(NAME name SOURCES file... [TORCH] [LIBRARIES lib...])
# Builds rle_<name>.so: hidden visibility, no undefined symbols, linked to the SDK (and to
# LibTorch with TORCH, which network plugins need; environment plugins must not use it). The
# calling directory is on the include path, so that a kernel file compiled per CPU level
# (RLE_KERNELS_FILE, rle/kernels/each_level.hpp) is named relative to it.
function(rle_add_plugin)
  cmake_parse_arguments(PLUGIN "TORCH" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT PLUGIN_NAME OR NOT PLUGIN_SOURCES)
    message(FATAL_ERROR "rle_add_plugin: NAME and SOURCES are required")
  endif()
  set(target rle_${PLUGIN_NAME})
  add_library(${target} MODULE ${PLUGIN_SOURCES})
  target_link_libraries(${target} PRIVATE rle::sdk ${PLUGIN_LIBRARIES})
  if(PLUGIN_TORCH)
    if(NOT TORCH_LIBRARIES)
      find_package(Torch REQUIRED)
    endif()
    target_link_libraries(${target} PRIVATE ${TORCH_LIBRARIES})
  endif()
  target_compile_features(${target} PRIVATE cxx_std_20)
  target_include_directories(${target} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  # -Wno-psabi (GCC, Clang): rle/kernels/simd.hpp passes 16-float vectors between always-inlined
  # functions only, never across an ABI, so the compilers' note that their ABI differs between CPU
  # levels does not apply.
  target_compile_options(${target} PRIVATE -ffp-contract=off $<$<CXX_COMPILER_ID:GNU,Clang>:-Wno-psabi>)
  target_link_options(${target} PRIVATE -Wl,--no-undefined)
  set_target_properties(${target} PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(RLE_PLUGIN_OUTPUT_DIR)  # inside rle's own tree
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${RLE_PLUGIN_OUTPUT_DIR}"
      INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${target} LIBRARY DESTINATION ${RLE_PLUGIN_INSTALL_DIR})
  endif()
endfunction()

# rle_add_plugin_test(NAME name [CONFIG file.toml] [SET table.key=value...])
# Adds the CTest test check_<name>: `engine check` on rle_<name>.so (every component it provides),
# with the config's values (CONFIG, relative to the calling directory) and overrides (SET, each
# passed as --set). It runs the engine of the installed package (rle_ENGINE, set by
# find_package(rle)); rle's own tree tests its plugins with integration_check instead.
function(rle_add_plugin_test)
  cmake_parse_arguments(CHECK "" "NAME;CONFIG" "SET" ${ARGN})
  if(NOT CHECK_NAME)
    message(FATAL_ERROR "rle_add_plugin_test: NAME is required")
  endif()
  if(NOT TARGET rle_${CHECK_NAME})
    message(FATAL_ERROR "rle_add_plugin_test: no plugin ${CHECK_NAME} (rle_add_plugin(NAME ${CHECK_NAME} ...) first)")
  endif()
  if(NOT rle_ENGINE)
    message(FATAL_ERROR "rle_add_plugin_test: no engine (find_package(rle) sets rle_ENGINE)")
  endif()
  set(plugin "$<TARGET_FILE:rle_${CHECK_NAME}>")
  set(command "${rle_ENGINE}" check "${plugin}" --plugin-path "${plugin}")
  if(CHECK_CONFIG)
    cmake_path(ABSOLUTE_PATH CHECK_CONFIG BASE_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
    list(APPEND command --config "${CHECK_CONFIG}")
  endif()
  foreach(value IN LISTS CHECK_SET)
    list(APPEND command --set "${value}")
  endforeach()
  add_test(NAME check_${CHECK_NAME} COMMAND ${command})
endfunction()
