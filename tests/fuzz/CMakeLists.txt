# libFuzzer targets, one per parser a user feeds (clang only: -DHANDFIT_FUZZ=ON with clang-14;
# scripts/fuzz.sh runs them). Each is built with the sanitizers the build enables, and CTest
# replays its seed corpus and the regression inputs of findings once (fuzz/<target>).
function(handfit_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "LIBS;SEEDS" ${ARGN})
  add_executable(${name} ${name}.cc)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} handfit_test_support)
  handfit_target_options(${name})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  file(GLOB regressions CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}/*)
  set(inputs)
  foreach(pattern ${ARG_SEEDS})
    file(GLOB found CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${pattern})
    list(APPEND inputs ${found})
  endforeach()
  list(APPEND inputs ${regressions})
  # Without an input a libFuzzer binary fuzzes until stopped.
  if(NOT inputs)
    message(FATAL_ERROR "${name}: no seed input matches '${ARG_SEEDS}'")
  endif()
  add_test(NAME fuzz/${name} COMMAND ${name} ${inputs})
  set_tests_properties(fuzz/${name} PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

# The seeds of each target, from the repository's own files (scripts/fuzz.sh reads the same lists
# from here).
set(HANDFIT_FUZZ_SEEDS_markers "tests/fuzz/seeds/markers/*")
set(HANDFIT_FUZZ_SEEDS_pose "assets/gestures/*.json")
set(HANDFIT_FUZZ_SEEDS_scene "scenes/default.json")
set(HANDFIT_FUZZ_SEEDS_rig "scenes/rigs/*.json")
set(HANDFIT_FUZZ_SEEDS_dataset_config "scenes/datasets/*.json;tests/dataset/data/*.json")
set(HANDFIT_FUZZ_SEEDS_calibration "tests/fuzz/seeds/calibration/*")
set(HANDFIT_FUZZ_SEEDS_palette "assets/markers.json")
set(HANDFIT_FUZZ_SEEDS_dataset_index "tests/fuzz/seeds/dataset_index/*")

handfit_add_fuzzer(fuzz_markers LIBS handfit::fitter SEEDS ${HANDFIT_FUZZ_SEEDS_markers})
handfit_add_fuzzer(fuzz_pose LIBS handfit::hand SEEDS ${HANDFIT_FUZZ_SEEDS_pose})
handfit_add_fuzzer(fuzz_scene LIBS handfit::scenes SEEDS ${HANDFIT_FUZZ_SEEDS_scene})
handfit_add_fuzzer(fuzz_rig LIBS handfit::scenes SEEDS ${HANDFIT_FUZZ_SEEDS_rig})
handfit_add_fuzzer(fuzz_dataset_config LIBS handfit::dataset SEEDS ${HANDFIT_FUZZ_SEEDS_dataset_config})
handfit_add_fuzzer(fuzz_calibration LIBS handfit::vision SEEDS ${HANDFIT_FUZZ_SEEDS_calibration})
handfit_add_fuzzer(fuzz_palette LIBS handfit::core SEEDS ${HANDFIT_FUZZ_SEEDS_palette})
handfit_add_fuzzer(fuzz_dataset_index LIBS handfit::dataset SEEDS ${HANDFIT_FUZZ_SEEDS_dataset_index})

# The seed lists for scripts/fuzz.sh.
set(seed_lines "")
foreach(target markers pose scene rig dataset_config calibration palette dataset_index)
  string(APPEND seed_lines "fuzz_${target} ${HANDFIT_FUZZ_SEEDS_${target}}\n")
endforeach()
file(WRITE ${PROJECT_BINARY_DIR}/fuzz/seeds.txt "${seed_lines}")
