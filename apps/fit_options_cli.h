#pragma once
// The fitter options shared by `handfit fit` and `handfit track`: --method and --hand-scale.

#include <cmath>
#include <exception>
#include <string>

#include "core/check.h"
#include "fitter/fitter.h"

namespace handfit::cli {

// `hand_scale` is "" (the model as is), a number, or "auto". Throws std::invalid_argument,
// prefixed with `command`, for an unknown method or a scale that is neither.
inline FitOptions FitOptionsFromCli(const std::string& command, const std::string& method,
                                    const std::string& hand_scale) {
  FitOptions options;
  options.method = FitMethodFromName(method);
  if (hand_scale == "auto") {
    options.auto_hand_scale = true;
  } else if (!hand_scale.empty()) {
    size_t used = 0;
    double s = 0.0;
    try {
      s = std::stod(hand_scale, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    HANDFIT_CHECK(used == hand_scale.size() && std::isfinite(s),
                  command << ": --hand-scale '" << hand_scale << "' is neither a number nor 'auto'");
    options.hand_scale = s;
  }
  options.Check();
  return options;
}

}  // namespace handfit::cli
