handfit_add_bench(NAME renderer_bench SRCS renderer_bench.cc LIBS handfit::scenes handfit::renderer PkgConfig::OSMESA ${OpenCV_LIBS})
