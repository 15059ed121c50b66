# Shared test helpers: matchers, temp dirs, running the CLI.
add_library(handfit_test_support INTERFACE)
target_include_directories(handfit_test_support INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(handfit_test_support INTERFACE GTest::gmock Eigen3::Eigen)

# GoogleTest, gmock, Eigen and nlohmann json, parsed once and reused by every test executable
# (about a third of a test file's compile time). Built with the same options as the tests, which REUSE_FROM needs.
if(HANDFIT_TEST_PCH)
  add_library(handfit_test_pch OBJECT test_pch.cc)
  target_link_libraries(handfit_test_pch PRIVATE GTest::gtest GTest::gmock Eigen3::Eigen)
  handfit_target_options(handfit_test_pch)
  target_precompile_headers(handfit_test_pch PRIVATE <gtest/gtest.h> <gmock/gmock.h> <Eigen/Core> <Eigen/Geometry>
                            <nlohmann/json.hpp> <string> <vector>)
endif()

# Each stage folder declares its own tests with handfit_add_test().
foreach(stage core hand fitter gestures renderer vision scenes silhouette dataset reports apps cluster python install)
  add_subdirectory(${stage})
endforeach()
if(HANDFIT_FUZZ)
  add_subdirectory(fuzz)
endif()
