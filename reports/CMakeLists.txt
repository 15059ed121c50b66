# handfit_reports: the paper-reproduction report (docs/reports.md).
# The infrastructure (statistics, gnuplot, HTML, targets, gesture recognition) needs only the hand
# model; the experiments need the fitter, and the end-to-end parts need renderer + vision + scenes.
# Parts whose upstream stage is not built are left out, and the report says so on its page.
set(HANDFIT_REPORTS_SRCS stats.cc gnuplot.cc html_writer.cc machine_info.cc targets.cc gesture_classifier.cc)
set(HANDFIT_REPORTS_LIBS handfit::hand)
set(HANDFIT_REPORTS_DEFS HANDFIT_REPORTS_VERSION="${HANDFIT_GIT_DESCRIBE}")
handfit_add_library(NAME handfit_reports SRCS ${HANDFIT_REPORTS_SRCS} PUBLIC ${HANDFIT_REPORTS_LIBS})
target_compile_definitions(handfit_reports PRIVATE ${HANDFIT_REPORTS_DEFS})
