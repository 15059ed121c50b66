// handfit: model-based articulated hand fitting (Lien & Huang 1998) and its synthetic
// validation harness. Thin: parse arguments, call the libraries, print.

#include <exception>
#include <glog/logging.h>
#include <iostream>
#include <new>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "apps/commands.h"
#include "handfit_version.h"  // generated at build time (cmake/WriteGitDescribe.cmake)

namespace {

// Ceres (through glog) and OpenCV print their own warnings on stderr ("Error in evaluating the
// ResidualBlock", "imread_(...): can't open/read file"), between and beside the command's messages.
// Every failure they describe reaches the command as a result or an exception and is reported once
// as `handfit: error: ...`, so only their errors are let through.
void QuietLibraryLogging(const char* argv0) {
  FLAGS_logtostderr = true;  // never log files in /tmp
  FLAGS_minloglevel = google::GLOG_ERROR;
  google::InitGoogleLogging(argv0);
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
}

}  // namespace

int main(int argc, char** argv) {
  QuietLibraryLogging(argv[0]);
  CLI::App app{
      "handfit: fit a 27-DOF hand model to seven coloured markers (Lien & Huang 1998), and validate it on "
      "offscreen-rendered stereo pairs."};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(HANDFIT_GIT_DESCRIBE));
  handfit::cli::RegisterPoseCommand(app);
  handfit::cli::RegisterFitCommand(app);
  handfit::cli::RegisterReportCommand(app);
  handfit::cli::RegisterCompareCommand(app);
  handfit::cli::RegisterRenderCommand(app);
  handfit::cli::RegisterDatasetCommand(app);
  handfit::cli::RegisterDetectCommands(app);
  handfit::cli::RegisterCalibrateCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::bad_alloc&) {
    std::cerr << "handfit: error: out of memory: the inputs need more memory than this machine can give (the "
                 "limits on image, grid and dataset sizes: docs/bad-inputs.md)\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "handfit: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
