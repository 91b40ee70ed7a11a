cmake_minimum_required(VERSION 3.25)
project(facebox VERSION 0.1.0 LANGUAGES CXX)

# facebox: headless facial motion capture appliance. See README.md and docs/.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# ccache, when there is one: CI builds two presets from a clean clone each time, and
# scripts/test.sh sets CCACHE_BASEDIR so that clones in other folders share the cache.
find_program(FACEBOX_CCACHE ccache)
if(FACEBOX_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${FACEBOX_CCACHE})
endif()

option(FACEBOX_PIPELINE_ONLY "Build only pipeline/ and its tests (cross builds)" OFF)
option(FACEBOX_WERROR "Treat warnings as errors" OFF)
# libFuzzer targets (tests/fuzz, the `fuzz` preset, clang only): builds just the few small
# libraries they need and the targets, nothing else (no daemon, tests or benches).
option(FACEBOX_FUZZ "Build only the libFuzzer targets of tests/fuzz (clang)" OFF)

add_compile_options(-Wall -Wextra -Wpedantic -Wno-missing-field-initializers)
# GCC 12 warns falsely on `"literal" + std::string` at -O2 (GCC bug 105329).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  add_compile_options(-Wno-restrict)
endif()
if(FACEBOX_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
if(FACEBOX_PIPELINE_ONLY AND CMAKE_CROSSCOMPILING)
  # Debian's libgtest-dev ships host libraries only, but also the sources (package googletest):
  # build GoogleTest for the target from them, under the names find_package(GTest) gives
  # (GoogleTest >= 1.11 defines those aliases itself; older sources get them here).
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL SYSTEM)
  foreach(lib gtest gtest_main)
    target_compile_options(${lib} PRIVATE -w)  # third-party code, not ours to warn about
    if(NOT TARGET GTest::${lib})
      add_library(GTest::${lib} ALIAS ${lib})
    endif()
  endforeach()
else()
  find_package(GTest REQUIRED)
endif()
enable_testing()

# Layers one way (pipeline/ <- hal/ <- firmware-app/): checked at every build, so an include
# that runs back up fails the build (cmake/check_layers.sh says where).
add_custom_target(check_layers ALL
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_layers.sh ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "Checking that includes run one way: pipeline <- hal <- firmware-app"
  VERBATIM)

# The libraries hal/, web/ and firmware-app/ link (the full build and the fuzz build).
macro(facebox_find_app_dependencies)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)
  find_package(nlohmann_json 3 REQUIRED)
  find_package(spdlog REQUIRED)
  find_package(CLI11 REQUIRED)
  include(cmake/FaceboxOpenCV.cmake)
  find_package(Threads REQUIRED)
endmacro()

if(FACEBOX_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FACEBOX_FUZZ needs clang (libFuzzer): cmake --preset fuzz")
  endif()
  # Only what tests/fuzz links is built: every library directory is out of `all`, and the
  # fuzz targets pull in the few libraries they need.
  facebox_find_app_dependencies()
  add_subdirectory(pipeline EXCLUDE_FROM_ALL)
  add_subdirectory(hal EXCLUDE_FROM_ALL)
  add_subdirectory(web EXCLUDE_FROM_ALL)
  add_subdirectory(firmware-app EXCLUDE_FROM_ALL)
  add_subdirectory(tests/fuzz)
  return()
endif()

add_subdirectory(pipeline)
if(NOT FACEBOX_PIPELINE_ONLY)
  facebox_find_app_dependencies()
  find_package(benchmark REQUIRED)
  add_subdirectory(hal)
  add_subdirectory(web)
  add_subdirectory(firmware-app)
  add_subdirectory(systemd)
  include(cmake/FaceboxPackaging.cmake)
  add_subdirectory(bench)
endif()
add_subdirectory(tests)
