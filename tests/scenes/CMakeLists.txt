handfit_add_test(NAME scenes/scene_test SRCS scene_test.cc LIBS handfit::scenes)
if(HANDFIT_GL_TESTS)
  handfit_add_test(NAME scenes/render_scene_gltest SRCS render_scene_gltest.cc LIBS handfit::scenes handfit::vision ${OpenCV_LIBS})
endif()
