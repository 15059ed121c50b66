# handfit_reports: the paper-reproduction report (docs/reports.md): the experiments (registry.h),
# their metrics, gnuplot figures and the HTML page.
handfit_add_library(NAME handfit_reports
  SRCS compare.cc registry.cc report.cc report_options.cc metrics.cc pose_errors.cc stats.cc gnuplot.cc html_writer.cc
       machine_info.cc targets.cc skeleton_overlay.cc skeleton_model.cc exp_model.cc noise_trials.cc exp_noise.cc exp_noise_maxima.cc
       exp_noise_page.cc exp_noise_tables.cc exp_fitting.cc exp_rotations.cc exp_tracking.cc e2e_common.cc exp_fig14.cc
       exp_e2e_accuracy.cc exp_e2e_gestures.cc exp_e2e_tracking.cc exp_e2e_speed.cc exp_hands.cc
       section_leads.cc
  PUBLIC handfit::scenes handfit::gestures handfit::silhouette handfit::fitter handfit::hand
  PRIVATE $<BUILD_INTERFACE:handfit_version_header> ${OpenCV_LIBS} Threads::Threads)
# GCC 12 reports a false -Wrestrict on `"literal" + std::string` at -O2/-O3 (GCC bug 105329);
# the experiments build many metric keys that way.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(handfit_reports PRIVATE -Wno-restrict)
endif()
