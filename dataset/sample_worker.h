#pragma once
// What one dataset worker (a thread or a child process of GenerateDataset) does with one sample:
// draw the scene, render both views, encode the files and, in the folders layout, write the
// sample folder. A webdataset worker hands the encoded files on to the run's tar writer.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/stopwatch.h"
#include "dataset/dataset_index.h"
#include "dataset/generator.h"
#include "dataset/sample_io.h"
#include "dataset/sample_renderer.h"
#include "dataset/scene_sampler.h"

namespace handfit::dataset {

// What every worker of a run reads (owned by GenerateDataset, outliving the workers).
struct WorkerInputs {
  const DatasetConfig& config;
  const GenerateOptions& options;
  const GestureLibrary& gestures;
  const std::vector<std::string>& images;  // background image files
};

struct SampleOutput {
  uint64_t index = 0;
  std::optional<SampleRecord> record;  // folders: the written sample's record
  std::vector<EncodedFile> files;      // webdataset: its tar members (calib.yml included)
};

class SampleWorker {
 public:
  // Creates the worker's SampleRenderer (its OSMesa context); throws std::runtime_error when no
  // context can be created. The time it takes is the timing's setup_s.
  explicit SampleWorker(const WorkerInputs& inputs);

  SampleOutput Produce(uint64_t index);
  std::string GlInfo() const { return renderer_.GlInfo(); }

  // The worker time spent since the last TakeTiming (or construction), by phase.
  PhaseTiming TakeTiming();

 private:
  void WriteFolder(uint64_t index, const SampledScene& scene, const std::vector<EncodedFile>& files, SampleOutput* out);

  const WorkerInputs& in_;
  Stopwatch::Clock::time_point setup_start_ = Stopwatch::Clock::now();  // before the renderer
  SampleRenderer renderer_;
  std::string scratch_;  // calib.yml of the webdataset layout goes through this file
  PhaseTiming timing_;
};

// Adds every phase of `from` but wall_s and index_s to `to`.
void AddTiming(const PhaseTiming& from, PhaseTiming* to);

}  // namespace handfit::dataset
