handfit_add_bench(NAME renderer_bench SRCS renderer_bench.cc LIBS handfit::scenes handfit::renderer PkgConfig::OSMESA ${OpenCV_LIBS})
# Bare-OSMesa reproducer of the two-thread crash and its fix (docs/renderer.md, "Threads").
handfit_add_bench(NAME osmesa_threads_repro SRCS osmesa_threads_repro.cc LIBS PkgConfig::OSMESA Threads::Threads)
# Before/after pixel comparison of the renderer's outputs (docs/renderer.md, "Speed").
handfit_add_bench(NAME render_diff SRCS render_diff.cc LIBS handfit::scenes handfit::renderer)
