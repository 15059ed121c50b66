#pragma once
// Each subcommand lives in its own cmd_*.cc and registers itself on the root CLI11 app. The
// callback it installs does the work; errors are thrown and reported once by main().

#include <CLI/CLI.hpp>

namespace handfit::cli {

void RegisterPoseCommand(CLI::App& app);
void RegisterFitCommand(CLI::App& app);
void RegisterReportCommand(CLI::App& app);
void RegisterRenderCommand(CLI::App& app);
void RegisterDatasetCommand(CLI::App& app);
void RegisterDetectCommands(CLI::App& app);  // detect, track

}  // namespace handfit::cli
