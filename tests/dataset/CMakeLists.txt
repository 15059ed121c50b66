handfit_add_test(NAME dataset/dataset_config_test SRCS dataset_config_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/scene_sampler_test SRCS scene_sampler_test.cc LIBS handfit::dataset)
if(HANDFIT_GL_TESTS)
  # Spawn the CLI: determinism, shards + merge, SIGKILL + --resume, verify on damaged datasets.
  handfit_add_test(NAME dataset/dataset_cli_gltest SRCS dataset_cli_gltest.cc LIBS handfit::dataset)
endif()
