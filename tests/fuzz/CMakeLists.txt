# libFuzzer targets (clang only), added by -DRLE_FUZZ=ON; tools/fuzz builds and runs them, with the
# whole project compiled with -fsanitize=address,undefined,fuzzer-no-link in its own build tree.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "RLE_FUZZ=ON needs clang for libFuzzer, e.g. -DCMAKE_CXX_COMPILER=clang++-14 (see tools/fuzz)")
endif()

# libFuzzer, linked as a plain (whole) archive rather than by -fsanitize=fuzzer: with that flag the clang
# driver puts libstdc++ ahead of the shared sanitizer runtime (-shared-libsan, which tools/fuzz uses so
# that plugins keep linking with -Wl,--no-undefined), and ASan refuses to start unless it comes first.
execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libclang_rt.fuzzer-x86_64.a
  OUTPUT_VARIABLE RLE_LIBFUZZER OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT EXISTS "${RLE_LIBFUZZER}")
  message(FATAL_ERROR "no libFuzzer for ${CMAKE_CXX_COMPILER} (Debian: apt-get install libclang-rt-14-dev)")
endif()

foreach(target fuzz_config fuzz_env fuzz_checkpoint fuzz_import fuzz_records)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE rle_engine)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(${target} PRIVATE -Wl,--whole-archive "${RLE_LIBFUZZER}" -Wl,--no-whole-archive)
  target_compile_definitions(${target} PRIVATE
    RLE_FUZZ_PLUGIN_DIR="${RLE_PLUGIN_OUTPUT_DIR}"
    RLE_FUZZ_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
  add_dependencies(${target} plugins)
endforeach()
# The checkpoint and import targets build the training state and networks themselves.
target_link_libraries(fuzz_checkpoint PRIVATE ${TORCH_LIBRARIES})
target_link_libraries(fuzz_import PRIVATE ${TORCH_LIBRARIES})
