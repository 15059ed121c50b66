handfit_add_test(NAME renderer/projection_test SRCS projection_test.cc LIBS handfit::renderer)
if(HANDFIT_GL_TESTS)
  handfit_add_test(NAME renderer/renderer_gltest SRCS renderer_gltest.cc LIBS handfit::renderer)
  handfit_add_test(NAME renderer/sphere_impostor_gltest SRCS sphere_impostor_gltest.cc LIBS handfit::renderer)
  # Concurrency stress: a quick run in the normal suite; the heavy entry repeats it many times.
  handfit_add_test(NAME renderer/renderer_threads_gltest SRCS renderer_threads_gltest.cc LIBS handfit::renderer)
  add_test(NAME renderer/renderer_threads_gltest.heavy COMMAND renderer_renderer_threads_gltest)
  set_tests_properties(renderer/renderer_threads_gltest.heavy PROPERTIES LABELS heavy
                       ENVIRONMENT "HANDFIT_STRESS_ITERATIONS=400" TIMEOUT 1800)
endif()
