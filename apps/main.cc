// handfit: model-based articulated hand fitting (Lien & Huang 1998) and its synthetic
// validation harness. Thin: parse arguments, call the libraries, print.

#include <exception>
#include <iostream>

#include <CLI/CLI.hpp>

#include "apps/commands.h"
#include "handfit_version.h"  // generated at build time (cmake/WriteGitDescribe.cmake)

int main(int argc, char** argv) {
  CLI::App app{
      "handfit: fit a 27-DOF hand model to seven coloured markers (Lien & Huang 1998), and validate it on "
      "offscreen-rendered stereo pairs."};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(HANDFIT_GIT_DESCRIBE));
  handfit::cli::RegisterPoseCommand(app);
  handfit::cli::RegisterFitCommand(app);
  handfit::cli::RegisterReportCommand(app);
  handfit::cli::RegisterRenderCommand(app);
  handfit::cli::RegisterDatasetCommand(app);
  handfit::cli::RegisterDetectCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "handfit: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
