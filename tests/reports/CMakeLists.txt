handfit_add_test(NAME reports/stats_test SRCS stats_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/gnuplot_test SRCS gnuplot_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/html_writer_test SRCS html_writer_test.cc LIBS handfit::reports)
# The quick report (about a minute on 2 cores) with the accuracy regression thresholds and the
# headless-Chromium check of the page.
handfit_add_test(NAME reports/report_quick_test SRCS report_quick_test.cc LIBS handfit::reports)
target_compile_definitions(reports_report_quick_test PRIVATE
  HANDFIT_THRESHOLDS_FILE="${CMAKE_CURRENT_SOURCE_DIR}/report_thresholds.json")
handfit_add_test(NAME reports/diff_metrics_test SRCS diff_metrics_test.cc LIBS handfit::core)
handfit_add_test(NAME reports/compare_test SRCS compare_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/skeleton_model_test SRCS skeleton_model_test.cc LIBS handfit::reports)
