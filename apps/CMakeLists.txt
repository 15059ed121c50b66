# handfit: the command-line interface (thin: parse arguments, call the libraries, print).
add_executable(handfit main.cc cmd_calibrate.cc cmd_compare.cc cmd_dataset.cc cmd_detect.cc cmd_fit.cc cmd_pose.cc cmd_render.cc cmd_report.cc
                       render_sequence.cc)
target_link_libraries(handfit PRIVATE handfit::hand handfit::fitter handfit::renderer handfit::vision handfit::scenes
                                      handfit::dataset handfit::reports CLI11::CLI11 handfit_version_header
                                      glog::glog opencv_core)
handfit_target_options(handfit)
handfit_unity_build(handfit)
