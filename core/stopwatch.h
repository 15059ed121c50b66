#pragma once
// A monotonic stopwatch (std::chrono::steady_clock) for the wall times the fitter, the CLI, the
// report and the pipelines measure.

#include <chrono>

namespace handfit {

class Stopwatch {
 public:
  using Clock = std::chrono::steady_clock;
  Stopwatch() : start_(Clock::now()) {}
  void Restart() { start_ = Clock::now(); }
  double ElapsedS() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  double ElapsedMs() const { return 1e3 * ElapsedS(); }
  double ElapsedUs() const { return std::chrono::duration<double, std::micro>(Clock::now() - start_).count(); }

 private:
  Clock::time_point start_;
};

// Seconds from `since` until now, for code that keeps time points rather than stopwatches.
inline double SecondsSince(Stopwatch::Clock::time_point since) {
  return std::chrono::duration<double>(Stopwatch::Clock::now() - since).count();
}

}  // namespace handfit
