# The Python module: rle/ (Python, Gymnasium's API) around _rle (pybind11, the engine's environments
# and run files). The build tree's python/ is importable as it is (PYTHONPATH=build/python); the
# install puts rle/ where Debian's python3 finds it.
set(RLE_PYTHON_OUTPUT_DIR "${CMAKE_BINARY_DIR}/python/rle")
pybind11_add_module(rle_python_module MODULE src/module.cpp src/envs.cpp)
target_link_libraries(rle_python_module PRIVATE rle_engine rle_render ${TORCH_LIBRARIES} fmt::fmt)
target_compile_options(rle_python_module PRIVATE -Wno-psabi)
set_target_properties(rle_python_module PROPERTIES OUTPUT_NAME _rle LIBRARY_OUTPUT_DIRECTORY "${RLE_PYTHON_OUTPUT_DIR}")
add_dependencies(rle_python_module plugins)

# Debian's python3 reads /usr/lib/python3/dist-packages, and /usr/local/lib/python3.X/dist-packages
# for a /usr/local prefix.
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(default_dir "lib/python3/dist-packages")
else()
  set(default_dir "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages")
endif()
set(RLE_PYTHON_INSTALL_DIR "${default_dir}" CACHE STRING "where cmake --install puts the rle Python package")

# Each tree's rle/_paths.py names its plugin directory relative to the package.
function(rle_python_paths out_dir package_dir plugin_dir)
  file(RELATIVE_PATH RLE_RELATIVE_PLUGIN_DIR "${package_dir}" "${plugin_dir}")
  configure_file(rle/_paths.py.in "${out_dir}/_paths.py" @ONLY)
endfunction()
rle_python_paths("${RLE_PYTHON_OUTPUT_DIR}" "${RLE_PYTHON_OUTPUT_DIR}" "${RLE_PLUGIN_OUTPUT_DIR}")
rle_python_paths("${CMAKE_CURRENT_BINARY_DIR}/install" "${CMAKE_INSTALL_PREFIX}/${RLE_PYTHON_INSTALL_DIR}/rle"
  "${CMAKE_INSTALL_PREFIX}/${RLE_PLUGIN_INSTALL_DIR}")

file(GLOB package_files CONFIGURE_DEPENDS rle/*.py)
foreach(file IN LISTS package_files)
  get_filename_component(name "${file}" NAME)
  configure_file("${file}" "${RLE_PYTHON_OUTPUT_DIR}/${name}" COPYONLY)
endforeach()

# The installed module finds the SDK library of the installed engine.
file(RELATIVE_PATH sdk_dir "${CMAKE_INSTALL_PREFIX}/${RLE_PYTHON_INSTALL_DIR}/rle" "${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}")
set_target_properties(rle_python_module PROPERTIES INSTALL_RPATH "$ORIGIN/${sdk_dir}")
install(TARGETS rle_python_module LIBRARY DESTINATION "${RLE_PYTHON_INSTALL_DIR}/rle")
install(FILES ${package_files} "${CMAKE_CURRENT_BINARY_DIR}/install/_paths.py" DESTINATION "${RLE_PYTHON_INSTALL_DIR}/rle")
