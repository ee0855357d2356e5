# The engine's parts live in a static library so the tests can link them; main.cpp is the CLI.
add_library(rle_engine STATIC src/adam.cpp src/blas.cpp src/config.cpp src/evaluate.cpp src/json.cpp src/model_io.cpp src/output.cpp src/progress.cpp
  src/registry.cpp src/report.cpp src/run_eval.cpp src/stats.cpp src/sweep.cpp src/tensorboard.cpp src/trainer.cpp)
target_include_directories(rle_engine PUBLIC src)
# sqrt of the (never negative) second moments vectorizes only without errno.
set_source_files_properties(src/adam.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
target_link_libraries(rle_engine PUBLIC rle::sdk PRIVATE ${TORCH_LIBRARIES} fmt::fmt tomlplusplus::tomlplusplus
  Boost::filesystem ${CMAKE_DL_LIBS})

add_executable(engine src/main.cpp)
target_link_libraries(engine PRIVATE rle_engine fmt::fmt)
set_target_properties(engine PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
install(TARGETS engine RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
