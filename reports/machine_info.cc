#include "reports/machine_info.h"

#include <chrono>
#include <ctime>
#include <fstream>
#include <thread>

#include "handfit_version.h"  // generated at build time (cmake/WriteGitDescribe.cmake)

namespace handfit {

MachineInfo ReadMachineInfo() {
  MachineInfo info;
  info.cores = static_cast<int>(std::thread::hardware_concurrency());
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      if (colon != std::string::npos) {
        info.cpu_model = line.substr(line.find_first_not_of(" \t", colon + 1));
        break;
      }
    }
  }
  if (info.cpu_model.empty()) info.cpu_model = "unknown";
  return info;
}

std::string HandfitVersion() { return HANDFIT_GIT_DESCRIBE; }

std::string IsoDateUtcNow() {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return buffer;
}

}  // namespace handfit
