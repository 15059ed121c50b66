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
option(HANDFIT_TESTS_NEED_CLI "Build the CLI before any test executable (the tests that run it need it)" ON)
option(HANDFIT_BUILD_PYTHON "Build the Python module (python/, pybind11 + numpy)" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(HandfitHelpers)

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
if(HANDFIT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
