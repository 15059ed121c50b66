# Small functions (not macros: they would leak variables) that every stage uses.

# -fuse-ld=<HANDFIT_LINKER> for every link (auto: mold, else lld, else the compiler's default).
function(handfit_choose_linker)
  include(CheckLinkerFlag)
  set(candidates ${HANDFIT_LINKER})
  if(HANDFIT_LINKER STREQUAL "auto")
    set(candidates mold lld)
  elseif(HANDFIT_LINKER STREQUAL "default")
    return()
  endif()
  foreach(linker ${candidates})
    string(MAKE_C_IDENTIFIER "HANDFIT_HAVE_LD_${linker}" have)
    check_linker_flag(CXX -fuse-ld=${linker} ${have})
    if(${have})
      add_link_options(-fuse-ld=${linker})
      message(STATUS "handfit: linking with ${linker}")
      return()
    endif()
  endforeach()
  if(NOT HANDFIT_LINKER STREQUAL "auto")
    message(FATAL_ERROR "HANDFIT_LINKER=${HANDFIT_LINKER}: the compiler cannot link with -fuse-ld=${HANDFIT_LINKER}")
  endif()
  message(STATUS "handfit: linking with the compiler's default linker (no mold or lld)")
endfunction()

# Compile options shared by every handfit target.
function(handfit_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wno-deprecated-declarations)
  if(HANDFIT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(HANDFIT_ASAN)
    target_compile_options(${target} PRIVATE -fsanitize=address -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=address)
  endif()
  if(HANDFIT_UBSAN)
    target_compile_options(${target} PRIVATE -fsanitize=undefined -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=undefined)
  endif()
  if(HANDFIT_FUZZ AND (HANDFIT_FUZZ_COVERAGE STREQUAL "all" OR target IN_LIST HANDFIT_FUZZ_COVERAGE))
    # Coverage feedback for libFuzzer (every target, or those HANDFIT_FUZZ_COVERAGE lists: it adds
    # a third to a compile); the fuzzers link the fuzzer itself.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
  if(HANDFIT_NAN_INIT)
    target_compile_definitions(${target} PRIVATE EIGEN_INITIALIZE_MATRICES_BY_NAN)
  endif()
endfunction()

# With HANDFIT_UNITY, the target's sources compile in batches of eight per translation unit: the
# Eigen, nlohmann json and OpenCV templates they share are parsed, instantiated and optimised once
# per batch instead of once per file (a library's compile CPU time falls by half or more).
function(handfit_unity_build target)
  set_target_properties(${target} PROPERTIES UNITY_BUILD ${HANDFIT_UNITY} UNITY_BUILD_BATCH_SIZE 8)
endfunction()

# handfit_add_library(NAME handfit_x SRCS a.cc b.cc PUBLIC deps... PRIVATE deps...)
# Declares the library, its alias handfit::x, its include root (the repository root when built,
# include/handfit when installed) and its install rules: the archive into the handfitTargets
# export set (cmake/HandfitInstall.cmake), the folder's headers under include/handfit/<folder>.
function(handfit_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC;PRIVATE" ${ARGN})
  add_library(${ARG_NAME} STATIC ${ARG_SRCS})
  string(REPLACE "handfit_" "" short ${ARG_NAME})
  add_library(handfit::${short} ALIAS ${ARG_NAME})
  set_target_properties(${ARG_NAME} PROPERTIES EXPORT_NAME ${short})
  target_include_directories(${ARG_NAME} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/handfit>)
  target_link_libraries(${ARG_NAME} PUBLIC ${ARG_PUBLIC} PRIVATE ${ARG_PRIVATE})
  # Where the data files are (palette, gestures, scenes): the source tree the library was built
  # from, also for an installed copy.
  target_compile_definitions(${ARG_NAME} PUBLIC
    HANDFIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HANDFIT_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets"
    HANDFIT_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
  handfit_target_options(${ARG_NAME})
  handfit_unity_build(${ARG_NAME})
  file(RELATIVE_PATH folder ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  install(TARGETS ${ARG_NAME} EXPORT handfitTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/handfit/${folder}
          FILES_MATCHING PATTERN "*.h")
endfunction()

# handfit_add_test(NAME stage/file_test SRCS file_test.cc LIBS deps... [LABELS l...])
# One executable per test file; CTest names are prefixed "stage/file_test." by gtest discovery.
function(handfit_add_test)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LIBS;LABELS" ${ARGN})
  string(REPLACE "/" "_" exe ${ARG_NAME})
  add_executable(${exe} ${ARG_SRCS})
  set_target_properties(${exe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  target_link_libraries(${exe} PRIVATE ${ARG_LIBS} handfit_test_support GTest::gtest_main GTest::gmock)
  handfit_target_options(${exe})
  if(HANDFIT_TEST_PCH)
    target_precompile_headers(${exe} REUSE_FROM handfit_test_pch)
  endif()
  set(props ENVIRONMENT "HANDFIT_CLI=${PROJECT_BINARY_DIR}/bin/handfit")
  if(ARG_LABELS)
    list(APPEND props LABELS "${ARG_LABELS}")
  endif()
  # Tests that run the CLI need it built first (a build of the parser tests alone, such as the
  # sanitizer job's, leaves it out: HANDFIT_TESTS_NEED_CLI=OFF).
  if(HANDFIT_TESTS_NEED_CLI)
    add_dependencies(${exe} handfit)
  endif()
  gtest_discover_tests(${exe} TEST_PREFIX "${ARG_NAME}." DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
endfunction()
