handfit_add_test(NAME dataset/dataset_config_test SRCS dataset_config_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/scene_sampler_test SRCS scene_sampler_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/output_layout_test SRCS output_layout_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/tar_io_test SRCS tar_io_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/png_codec_test SRCS png_codec_test.cc LIBS handfit::dataset)
handfit_add_test(NAME dataset/image_noise_test SRCS image_noise_test.cc LIBS handfit::dataset)
if(HANDFIT_GL_TESTS)
  # Spawn the CLI: determinism, shards + merge, SIGKILL + --resume, verify on damaged datasets.
  handfit_add_test(NAME dataset/dataset_cli_gltest SRCS dataset_cli_gltest.cc LIBS handfit::dataset)
  handfit_add_test(NAME dataset/msaa_edges_gltest SRCS msaa_edges_gltest.cc LIBS handfit::dataset)
  # The same for --format webdataset, and GNU tar reading its tar files.
  # Worker processes: a killed worker, SIGTERM/SIGINT of the run, a worker's exception.
  handfit_add_test(NAME dataset/dataset_workers_gltest SRCS dataset_workers_gltest.cc LIBS handfit::dataset)
  # Worker processes and threads in one process: the same bytes, no child left.
  handfit_add_test(NAME dataset/worker_process_gltest SRCS worker_process_gltest.cc LIBS handfit::dataset)
  handfit_add_test(NAME dataset/dataset_webdataset_gltest SRCS dataset_webdataset_gltest.cc LIBS handfit::dataset)
endif()
