# Shared test helpers: matchers, temp dirs, running the CLI.
add_library(handfit_test_support INTERFACE)
target_include_directories(handfit_test_support INTERFACE ${PROJECT_SOURCE_DIR})
target_link_libraries(handfit_test_support INTERFACE GTest::gmock Eigen3::Eigen)

# Each stage folder declares its own tests with handfit_add_test().
foreach(stage core hand fitter gestures renderer vision scenes silhouette dataset reports apps cluster python install)
  add_subdirectory(${stage})
endforeach()
if(HANDFIT_FUZZ)
  add_subdirectory(fuzz)
endif()
