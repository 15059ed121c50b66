#include "core/malloc_tuning.h"

#include <mutex>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace handfit {

void KeepFreedMemoryForReuse() {
#if defined(__GLIBC__)
  static std::once_flag once;
  std::call_once(once, [] {
    constexpr int kMmapThresholdBytes = 32 << 20;  // DEFAULT_MMAP_THRESHOLD_MAX on 64-bit
    constexpr int kTrimThresholdBytes = 256 << 20;
    // Both: setting either one also turns off glibc's dynamic thresholds.
    mallopt(M_MMAP_THRESHOLD, kMmapThresholdBytes);
    mallopt(M_TRIM_THRESHOLD, kTrimThresholdBytes);
  });
#endif
}

}  // namespace handfit
