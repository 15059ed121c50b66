#pragma once
// Facts about the run that the report prints: the version, the machine, the date.

#include <string>

namespace handfit {

struct MachineInfo {
  std::string cpu_model;  // /proc/cpuinfo "model name" (or "unknown")
  int cores = 0;          // std::thread::hardware_concurrency()
};

MachineInfo ReadMachineInfo();
// `git describe` of the source tree at configure time (CMake's HANDFIT_GIT_DESCRIBE).
std::string HandfitVersion();
// Current UTC time as "2024-05-01T12:34:56Z".
std::string IsoDateUtcNow();

}  // namespace handfit
