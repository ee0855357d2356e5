# The plugin lunar_lander_box2d23: rle's lunar_lander.cpp compiled against Box2D 2.3's sources,
# the physics Gymnasium's LunarLander runs on (pybox2d 2.3.10), built out of tree against an
# installed rle SDK. Debian ships Box2D 2.4.1 only, so the sources are the caller's:
#   cmake -S tools/box2d23 -B build23 -DCMAKE_PREFIX_PATH=/path/to/rle/prefix \
#         -DBOX2D23_SOURCE=/path/to/pybox2d-2.3.10/Box2D
# tools/reproduce --box2d23 DIR does this; docs/reproduction.md says what it measures.
cmake_minimum_required(VERSION 3.25)
project(rle_box2d23 LANGUAGES CXX)

find_package(rle 0.2 REQUIRED)

set(BOX2D23_SOURCE "" CACHE PATH "Box2D 2.3's source folder (the one holding Box2D.h)")
if(NOT EXISTS "${BOX2D23_SOURCE}/Box2D.h" OR NOT EXISTS "${BOX2D23_SOURCE}/Common/b2Settings.cpp")
  message(FATAL_ERROR "BOX2D23_SOURCE='${BOX2D23_SOURCE}' is not Box2D 2.3's source folder (no Box2D.h, Common/b2Settings.cpp)")
endif()
file(STRINGS "${BOX2D23_SOURCE}/Common/b2Settings.cpp" version REGEX "b2_version = {2, 3,")
if(NOT version)
  message(FATAL_ERROR "BOX2D23_SOURCE='${BOX2D23_SOURCE}': Common/b2Settings.cpp is not Box2D 2.3")
endif()

file(GLOB_RECURSE box2d_sources CONFIGURE_DEPENDS "${BOX2D23_SOURCE}/*.cpp")
add_library(box2d23 STATIC ${box2d_sources})
# Box2D 2.3 includes itself as <Box2D/...>: its parent folder is the include root.
cmake_path(GET BOX2D23_SOURCE PARENT_PATH box2d_root)
target_include_directories(box2d23 SYSTEM PUBLIC "${box2d_root}")
# pybox2d's b2Settings.h turns a failed b2Assert into Python's AssertionError before throwing; out
# of Python a stub Python.h leaves the throw alone. Upstream Box2D 2.3 sources do not need it.
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/python_stub/Python.h"
  "#pragma once\n#define PyErr_SetString(type, message) ((void)(message))\n")
target_include_directories(box2d23 SYSTEM PUBLIC "${CMAKE_CURRENT_BINARY_DIR}/python_stub")
# As pybox2d builds it: no FMA contraction, so that float arithmetic is Gymnasium's.
target_compile_options(box2d23 PRIVATE -ffp-contract=off -w)
set_target_properties(box2d23 PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden)

rle_add_plugin(NAME lunar_lander_box2d23
               SOURCES "${CMAKE_CURRENT_SOURCE_DIR}/../../plugins/env/lunar_lander/lunar_lander.cpp"
               LIBRARIES box2d23)
target_compile_definitions(rle_lunar_lander_box2d23 PRIVATE RLE_BOX2D_23)
