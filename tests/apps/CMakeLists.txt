# The CLI as a whole: the bad-input catalogue of docs/bad-inputs.md replayed, and what every
# command's outputs promise (written safely, streamed, bounded).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME apps/bad_inputs
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs.py
                 --cli ${PROJECT_BINARY_DIR}/bin/handfit --doc ${PROJECT_SOURCE_DIR}/docs/bad-inputs.md)
set_tests_properties(apps/bad_inputs PROPERTIES TIMEOUT 900)
handfit_add_test(NAME apps/output_cli_test SRCS output_cli_test.cc LIBS handfit::core)
handfit_add_test(NAME apps/memory_cli_test SRCS memory_cli_test.cc LIBS handfit::core)
