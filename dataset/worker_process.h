#pragma once
// Dataset workers as child processes. OSMesa has one screen per process and llvmpipe one
// rasteriser per screen, so two contexts of one process queue on one rasteriser; a worker per
// process renders on its own. The children are fork()ed from the calling thread before any
// OSMesa context exists in the process (a fork copies only the calling thread: a child of a
// process whose rasteriser threads already run would wait on threads it does not have).
//
// Protocol, over one AF_UNIX stream socket per child: the parent sends todo positions (8 bytes
// each), one at a time, and shuts its side down when there are no more; the child answers each
// with a result frame (the sample's record, or its encoded files in the webdataset layout, and
// the worker time it took). Frames: a type byte, a 64-bit payload size, the payload.
//
// A child that throws sends its message and exits 1; a child that ends without being told to
// (killed, crashed) shows as end-of-file on its socket. Either way the parent lets the other
// children finish their current sample, reaps every child and throws naming the job. A child
// gets SIGKILL when the parent dies (PR_SET_PDEATHSIG), so killing the parent leaves no workers.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dataset/generator.h"
#include "dataset/sample_worker.h"

namespace handfit::dataset {

struct WorkerProcessHooks {
  // Whether todo position `k` may be handed out now (webdataset: within the writer's window).
  // Must be true for the lowest position not yet delivered.
  std::function<bool(size_t k)> may_assign;
  // A finished sample (in the parent), in the order the children deliver them.
  std::function<void(size_t k, SampleOutput output)> on_result;
  // Between messages, at least every 50 ms: `done` samples delivered so far.
  std::function<void(uint64_t done)> on_tick;
};

struct WorkerProcessSummary {
  uint64_t done = 0;
  PhaseTiming timing;  // the children's, summed
  std::string gl_info;
};

// Renders todo[0..) with `jobs` child processes. Throws std::runtime_error naming the job when a
// child fails or ends early; whatever a hook throws is rethrown after the children are reaped.
WorkerProcessSummary RunWorkerProcesses(const WorkerInputs& inputs, const std::vector<uint64_t>& todo, int jobs,
                                        const WorkerProcessHooks& hooks);

}  // namespace handfit::dataset
