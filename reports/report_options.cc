#include "reports/report_options.h"

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <string>

#include "core/check.h"
#include "reports/registry.h"

namespace handfit {

void ReportOptions::Check() const {
  HANDFIT_CHECK(!out_dir.empty(), "report: --out must name a folder");
  HANDFIT_CHECK(noise_trials >= 0 && noise_trials <= 1000000, "report: noise trials " << noise_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(sweep_trials >= 0 && sweep_trials <= 1000000, "report: sweep trials " << sweep_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(fixed_gesture_trials >= 0 && fixed_gesture_trials <= 1000000,
                "report: fixed-gesture trials " << fixed_gesture_trials << " outside [0, 1e6]");
  HANDFIT_CHECK(e2e_frames >= 0 && e2e_frames <= 100000, "report: e2e frames " << e2e_frames << " outside [0, 1e5]");
  hand_shape.Check();
  for (const std::string& id : only) {
    const std::vector<std::string> ids = ReportExperimentIds();
    std::string known;
    for (const std::string& k : ids) known += " " + k;
    HANDFIT_CHECK(std::find(ids.begin(), ids.end(), id) != ids.end(),
                  "report: unknown section '" << id << "' (known:" << known << ")");
  }
}

bool ReportOptions::Selected(const std::string& section_id) const {
  return only.empty() || std::find(only.begin(), only.end(), section_id) != only.end();
}

double ProgressLog::ElapsedS() const { return clock_.ElapsedS(); }

void ProgressLog::Line(const std::string& text) const {
  char stamp[32];
  std::snprintf(stamp, sizeof(stamp), "[report %7.1f s] ", ElapsedS());
  std::cerr << stamp << text << std::endl;
}

}  // namespace handfit
