cmake_minimum_required(VERSION 3.25)
project(grain VERSION 0.1.0 LANGUAGES C CXX)  # C for FindHDF5's probe

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GRAIN_NATIVE "Compile for this machine's CPU (-march=native)" ON)
option(GRAIN_BUILD_TESTS "Build the tests" ON)
option(GRAIN_BUILD_BENCH "Build the benchmarks" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports false "may be used uninitialized" warnings inside its own AVX-512
  # intrinsics as Eigen inlines them (GCC bug 105593, fixed in GCC 13).
  add_compile_options(-Wno-maybe-uninitialized)
endif()
if(GRAIN_NATIVE)
  add_compile_options(-march=native)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)

include(cmake/GitVersion.cmake)

add_subdirectory(common)
add_subdirectory(formats)
add_subdirectory(metrics)
add_subdirectory(scene)
add_subdirectory(models)
add_subdirectory(planning)
add_subdirectory(reports)
add_subdirectory(runner)

if(GRAIN_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(GRAIN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
