# flexchain: LIGGGHTS 3.8.0 with the flexible-chain styles of src_plugin/ compiled in.
#
#   cmake -S . -B build && cmake --build build --parallel
#
# produces build/liggghts. See README.md for the options.
cmake_minimum_required(VERSION 3.21)
project(flexchain LANGUAGES C CXX)

set(LIGGGHTS_SOURCE_DIR "" CACHE PATH
    "A LIGGGHTS-PUBLIC 3.8.x src/ tree to build instead of Debian's source package")
set(FLEXCHAIN_CACHE_DIR "" CACHE PATH
    "Where the verified LIGGGHTS tarball is kept (default: the project's cache folder)")
option(FLEXCHAIN_NATIVE "Compile with -march=native (the binary may not run on other CPUs)" OFF)

# The project's cache folder, the same rule as bench_packing.cache_root() (README, "Caches"):
# $FLEXCHAIN_CACHE_DIR, else $XDG_CACHE_HOME/flexchain, else ~/.cache/flexchain.
if(NOT FLEXCHAIN_CACHE_DIR)
  if(NOT "$ENV{FLEXCHAIN_CACHE_DIR}" STREQUAL "")
    set(FLEXCHAIN_CACHE_DIR "$ENV{FLEXCHAIN_CACHE_DIR}")
  elseif(NOT "$ENV{XDG_CACHE_HOME}" STREQUAL "")
    set(FLEXCHAIN_CACHE_DIR "$ENV{XDG_CACHE_HOME}/flexchain")
  else()
    set(FLEXCHAIN_CACHE_DIR "$ENV{HOME}/.cache/flexchain")
  endif()
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# ccache with paths made relative to the build tree, so that a fresh clone in another
# folder (CI) reuses the cache of an earlier build.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(launcher "${CMAKE_COMMAND}" -E env "CCACHE_BASEDIR=${CMAKE_BINARY_DIR}" "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER ${launcher})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${launcher})
endif()

include(cmake/LiggghtsSource.cmake)

# --- the tree to compile ----------------------------------------------------------------------
file(GLOB FLEXCHAIN_PATCHES CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/patches/*.patch")
list(SORT FLEXCHAIN_PATCHES)
file(GLOB FLEXCHAIN_PLUGIN_FILES CONFIGURE_DEPENDS
     "${PROJECT_SOURCE_DIR}/src_plugin/*.cpp"
     "${PROJECT_SOURCE_DIR}/src_plugin/*.h"
     "${PROJECT_SOURCE_DIR}/src_plugin/*.whitelist")
# An edit to any of them re-runs this configure step, which merges only what changed.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${FLEXCHAIN_PATCHES} ${FLEXCHAIN_PLUGIN_FILES})

flexchain_pristine_source()
flexchain_merge_tree("${LIGGGHTS_PRISTINE_SRC}" "${FLEXCHAIN_PATCHES}" "${FLEXCHAIN_PLUGIN_FILES}")
flexchain_generate_styles("${LIGGGHTS_MERGED_SRC}")
message(STATUS "LIGGGHTS ${LIGGGHTS_VERSION} from ${LIGGGHTS_PRISTINE_SRC}, merged into ${LIGGGHTS_MERGED_SRC}")

# --- dependencies -----------------------------------------------------------------------------
find_package(MPI REQUIRED COMPONENTS C CXX)
find_package(JPEG REQUIRED)
# Only the modules LIGGGHTS uses: a plain find_package(VTK) drags in Debian VTK's Qt modules.
find_package(VTK 9 REQUIRED COMPONENTS
  CommonCore CommonDataModel CommonExecutionModel FiltersCore FiltersGeneral
  IOLegacy IOXML IOParallelXML ParallelMPI)

# --- the executable ---------------------------------------------------------------------------
file(GLOB LIGGGHTS_SOURCES "${LIGGGHTS_MERGED_SRC}/*.cpp")
add_executable(liggghts ${LIGGGHTS_SOURCES})
set_target_properties(liggghts PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
target_include_directories(liggghts PRIVATE "${LIGGGHTS_MERGED_SRC}")
target_compile_definitions(liggghts PRIVATE LAMMPS_VTK LAMMPS_JPEG)
# LIGGGHTS 3.8 is C++11 code; these are the flags of its own Makefiles.
target_compile_options(liggghts PRIVATE
  -std=c++11 -funroll-loops -fstrict-aliasing -Wall -Wno-uninitialized -Wno-literal-suffix
  $<$<BOOL:${FLEXCHAIN_NATIVE}>:-march=native>)
target_link_libraries(liggghts PRIVATE MPI::MPI_CXX JPEG::JPEG ${VTK_LIBRARIES})
vtk_module_autoinit(TARGETS liggghts MODULES ${VTK_LIBRARIES})
