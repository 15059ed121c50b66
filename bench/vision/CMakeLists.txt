handfit_add_bench(NAME vision_bench
  SRCS vision_bench.cc ${PROJECT_SOURCE_DIR}/tests/vision/synthetic_stereo.cc
  LIBS handfit::vision handfit::scenes)
