#pragma once
// Each subcommand lives in its own cmd_*.cc and registers itself on the root CLI11 app. The
// callback it installs does the work; errors are thrown and reported once by main().

#include <iostream>
#include <string>
#include <sys/resource.h>

#include <CLI/CLI.hpp>

#include "core/output_file.h"

namespace handfit::cli {

// Where a command prints its own messages: stderr when its output `out_path` is stdout, so that
// the two do not mix; stdout otherwise.
inline std::ostream& MessageStream(const std::string& out_path) {
  return IsStdoutPath(out_path) ? std::cerr : std::cout;
}

void RegisterPoseCommand(CLI::App& app);
void RegisterFitCommand(CLI::App& app);
void RegisterReportCommand(CLI::App& app);
void RegisterCompareCommand(CLI::App& app);
void RegisterRenderCommand(CLI::App& app);
void RegisterDatasetCommand(CLI::App& app);
void RegisterDetectCommands(CLI::App& app);  // detect, track
void RegisterCalibrateCommands(CLI::App& app);  // calibrate, hand sample

// The process's peak resident memory so far, MB (getrusage), for the commands' timing lines.
inline double PeakResidentMemoryMb() {
  struct rusage usage {};
  ::getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

}  // namespace handfit::cli
