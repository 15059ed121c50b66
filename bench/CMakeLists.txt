find_package(benchmark REQUIRED)

# `bench` builds every benchmark (the folder is outside `all`).
add_custom_target(bench)

# handfit_add_bench(NAME stage_bench SRCS a.cc LIBS deps...): lands in build/bin/.
function(handfit_add_bench)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LIBS} benchmark::benchmark)
  handfit_target_options(${ARG_NAME})
  add_dependencies(bench ${ARG_NAME})
endfunction()

foreach(stage fitter renderer vision dataset reports)
  add_subdirectory(${stage})
endforeach()
