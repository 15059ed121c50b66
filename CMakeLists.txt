cmake_minimum_required(VERSION 3.25)
project(handfit VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HANDFIT_BUILD_TESTS "Build the GoogleTest suites" ON)
option(HANDFIT_BUILD_BENCH "Build the Google Benchmark suites" ON)
option(HANDFIT_GL_TESTS "Build tests that need OSMesa" ON)
option(HANDFIT_WERROR "Treat warnings as errors" OFF)
option(HANDFIT_ASAN "Build with AddressSanitizer" OFF)
option(HANDFIT_UBSAN "Build with UndefinedBehaviorSanitizer" OFF)
option(HANDFIT_NAN_INIT "Initialise Eigen matrices with NaN (test builds)" OFF)
option(HANDFIT_FUZZ "Build the libFuzzer targets in tests/fuzz (clang)" OFF)
set(HANDFIT_FUZZ_COVERAGE all CACHE STRING "With HANDFIT_FUZZ: the targets built with coverage feedback (all, or a list)")
option(HANDFIT_TESTS_NEED_CLI "Build the CLI before any test executable (the tests that run it need it)" ON)
option(HANDFIT_BUILD_PYTHON "Build the Python module (python/, pybind11 + numpy)" ON)
option(HANDFIT_UNITY "Compile the libraries, the CLI and the Python module in unity batches (faster fresh builds)" ON)
option(HANDFIT_TEST_PCH "Precompile GoogleTest and Eigen once for every test executable" ON)
# The linker: `auto` takes mold, else lld, when the compiler can use it (about 80 executables
# link the static stages, Ceres and OpenCV; GNU ld spends most of a rebuild's time there).
set(HANDFIT_LINKER auto CACHE STRING "Linker for -fuse-ld: auto, mold, lld, bfd or default")
option(HANDFIT_CCACHE "Compile through ccache when it is installed and no launcher is set" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(HandfitHelpers)
handfit_choose_linker()
find_program(HANDFIT_CCACHE_PROGRAM ccache)
if(HANDFIT_CCACHE AND HANDFIT_CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  # ccache caches compiles that use a precompiled header only with this sloppiness.
  set(launcher ${CMAKE_COMMAND} -E env CCACHE_SLOPPINESS=pch_defines,time_macros ${HANDFIT_CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${launcher})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${launcher})
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
find_package(assimp REQUIRED)
find_package(glm REQUIRED CONFIG)
find_package(Ceres REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(Threads REQUIRED)

if(HANDFIT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Build-time facts the code needs at run time: the version (`git describe`) as a generated header,
# re-written on every build when it changed (cmake/WriteGitDescribe.cmake). Targets that stamp it
# link handfit_version_header.
set(HANDFIT_GENERATED_DIR ${PROJECT_BINARY_DIR}/generated)
add_custom_target(handfit_version ALL
                  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                          -DOUT=${HANDFIT_GENERATED_DIR}/handfit_version.h
                          -P ${PROJECT_SOURCE_DIR}/cmake/WriteGitDescribe.cmake
                  BYPRODUCTS ${HANDFIT_GENERATED_DIR}/handfit_version.h
                  COMMENT "Stamping the version (git describe)")
add_library(handfit_version_header INTERFACE)
target_include_directories(handfit_version_header INTERFACE ${HANDFIT_GENERATED_DIR})
add_dependencies(handfit_version_header handfit_version)

# The stages, lower layers first (README "Layout").
foreach(stage core hand fitter gestures renderer vision scenes silhouette dataset reports apps)
  add_subdirectory(${stage})
endforeach()
if(HANDFIT_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(HANDFIT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
include(HandfitInstall)
# The benchmarks are not part of `all` (nor of `make test`): `make bench` builds them.
if(HANDFIT_BUILD_BENCH)
  add_subdirectory(bench EXCLUDE_FROM_ALL)
endif()
