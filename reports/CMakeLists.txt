# handfit_reports: the paper-reproduction report (docs/reports.md).
# The infrastructure (statistics, gnuplot, HTML, targets, gesture recognition) needs only the hand
# model; the experiments need the fitter, and the end-to-end parts need renderer + vision + scenes.
# Parts whose upstream stage is not built are left out, and the report says so on its page.
set(srcs stats.cc gnuplot.cc html_writer.cc machine_info.cc targets.cc gesture_classifier.cc experiment.cc report.cc)
set(public_libs handfit::hand)
set(private_libs handfit_version_header)
set(defs)
if(TARGET handfit_fitter)
  list(APPEND srcs exp_model.cc exp_noise.cc exp_fitting.cc exp_tracking.cc)
  list(APPEND public_libs handfit::fitter)
  list(APPEND defs HANDFIT_REPORTS_HAVE_FITTER)
  if(TARGET handfit_renderer AND TARGET handfit_vision AND TARGET handfit_scenes AND TARGET handfit_silhouette
     AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/exp_e2e.cc)
    list(APPEND srcs stereo_pipeline.cc skeleton_overlay.cc exp_e2e.cc)
    list(APPEND public_libs handfit::renderer handfit::vision handfit::scenes handfit::silhouette)
    list(APPEND private_libs ${OpenCV_LIBS} Threads::Threads)
    list(APPEND defs HANDFIT_REPORTS_HAVE_E2E)
  endif()
endif()
handfit_add_library(NAME handfit_reports SRCS ${srcs} PUBLIC ${public_libs} PRIVATE ${private_libs})
target_compile_definitions(handfit_reports PRIVATE ${defs})
# Tests and benchmarks need to know which parts were compiled in.
set(HANDFIT_REPORTS_HAVE_E2E_TARGETS OFF PARENT_SCOPE)
if(TARGET handfit_fitter AND TARGET handfit_renderer AND TARGET handfit_vision AND TARGET handfit_scenes
   AND TARGET handfit_silhouette AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/exp_e2e.cc)
  set(HANDFIT_REPORTS_HAVE_E2E_TARGETS ON PARENT_SCOPE)
endif()
# GCC 12 reports a false -Wrestrict on `"literal" + std::string` at -O2/-O3 (GCC bug 105329);
# the experiments build many metric keys that way.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(handfit_reports PRIVATE -Wno-restrict)
endif()
