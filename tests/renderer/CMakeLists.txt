handfit_add_test(NAME renderer/projection_test SRCS projection_test.cc LIBS handfit::renderer)
if(HANDFIT_GL_TESTS)
  handfit_add_test(NAME renderer/renderer_gltest SRCS renderer_gltest.cc LIBS handfit::renderer)
endif()
