#pragma once

namespace handfit {

// Makes glibc malloc keep freed memory for reuse instead of handing it back to the kernel
// between frames. Called once per process by the Renderer (idempotent, thread-safe).
//
// Why: every frame, llvmpipe allocates and frees per-draw vertex buffers and we allocate the
// output images, a few MiB in all. With glibc's defaults the dynamic mmap threshold and the
// trim threshold that follows it (2x) depend on which sizes happened to be freed first, so a
// run either reuses that memory or shrinks the heap with brk() after each frame and page-faults
// ~1000 fresh pages into it on the next (measured: 10.6 vs 27 ms per stereo frame, same binary,
// alternating between runs). A fixed mmap threshold of 32 MiB (glibc's maximum on 64-bit) and a
// trim threshold of 256 MiB keep the frame loop's memory mapped: peak RSS stays at its high-water
// mark, which is what a render loop wants. docs/renderer.md, "Allocator state", has the numbers.
// A no-op on other C libraries.
void KeepFreedMemoryForReuse();

}  // namespace handfit
