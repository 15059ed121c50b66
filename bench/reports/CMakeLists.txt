# The end-to-end stereo-frame benchmark needs the renderer, vision and scenes stages.
if(HANDFIT_REPORTS_HAVE_E2E_TARGETS)
  handfit_add_bench(NAME e2e_bench SRCS e2e_bench.cc LIBS handfit::reports)
endif()
