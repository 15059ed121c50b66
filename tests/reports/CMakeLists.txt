handfit_add_test(NAME reports/stats_test SRCS stats_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/gnuplot_test SRCS gnuplot_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/html_writer_test SRCS html_writer_test.cc LIBS handfit::reports)
handfit_add_test(NAME reports/gesture_classifier_test SRCS gesture_classifier_test.cc LIBS handfit::reports)
