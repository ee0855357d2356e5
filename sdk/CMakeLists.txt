# librle_sdk.so: what a plugin builds against. Installed with its headers and a CMake package:
#   find_package(rle)  +  rle_add_plugin(NAME my_env SOURCES my_env.cpp)  +  rle_add_plugin_test(NAME my_env)
string(REGEX MATCH "^[0-9]+\\.[0-9]+" RLE_TORCH_VERSION "${Torch_VERSION}")
configure_file(include/rle/version.hpp.in "${CMAKE_CURRENT_BINARY_DIR}/include/rle/version.hpp" @ONLY)

add_library(rle_sdk SHARED src/config.cpp src/pymath.cpp src/random.cpp)
add_library(rle::sdk ALIAS rle_sdk)
target_include_directories(rle_sdk PUBLIC
  "$<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>"
  "$<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>"
  "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>")
target_compile_features(rle_sdk PUBLIC cxx_std_20)
set_target_properties(rle_sdk PROPERTIES
  EXPORT_NAME sdk VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  CXX_VISIBILITY_PRESET default VISIBILITY_INLINES_HIDDEN OFF)
target_link_options(rle_sdk PRIVATE -Wl,--no-undefined)

include(cmake/rlePlugin.cmake)

include(CMakePackageConfigHelpers)
# The installed engine, which rle_add_plugin_test() runs (engine/CMakeLists.txt installs it there).
set(RLE_ENGINE_INSTALL_PATH "${CMAKE_INSTALL_BINDIR}/engine")
install(TARGETS rle_sdk EXPORT rleTargets LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/rle DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/include/rle/version.hpp" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/rle)
install(EXPORT rleTargets NAMESPACE rle:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rle)
configure_package_config_file(cmake/rleConfig.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/rleConfig.cmake"
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rle PATH_VARS RLE_PLUGIN_INSTALL_DIR RLE_ENGINE_INSTALL_PATH)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/rleConfigVersion.cmake" COMPATIBILITY SameMajorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/rleConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/rleConfigVersion.cmake"
  cmake/rlePlugin.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rle)
install(DIRECTORY template/ DESTINATION ${CMAKE_INSTALL_DATADIR}/rle/template)
