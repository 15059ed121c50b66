# Synthetic datasets: config, sampling, rendering through the OSMesa renderer, sample files
# (folders or webdataset tar files), manifest/COCO annotations, shards and verify. libdeflate
# (PNG encoding) and OpenSSL (SHA-256) stay PRIVATE; PNG decoding is vision's (libpng).
find_package(OpenSSL REQUIRED)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET libdeflate)
handfit_add_library(NAME handfit_dataset
  SRCS dataset_config.cc scene_sampler.cc sample_renderer.cc sample_io.cc png_codec.cc output_layout.cc tar_io.cc webdataset_io.cc
       dataset_index.cc sample_worker.cc worker_process.cc generator.cc verify.cc verify_sample.cc sha256.cc
  PUBLIC handfit::renderer handfit::vision handfit::hand Threads::Threads
  PRIVATE OpenSSL::Crypto PkgConfig::LIBDEFLATE)
# Links the scene layer (rig geometry, ground truth) when the build has it.
if(TARGET handfit_scenes)
  target_link_libraries(handfit_dataset PUBLIC handfit::scenes)
endif()
