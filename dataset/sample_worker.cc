#include "dataset/sample_worker.h"

#include <algorithm>
#include <filesystem>
#include <functional>
#include <thread>
#include <unistd.h>
#include <utility>

#include "core/check.h"
#include "core/stopwatch.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

// A per-worker name part for temporary files: "<pid>.<thread>".
std::string WorkerTag() {
  return StrCat(::getpid(), ".", std::hash<std::thread::id>{}(std::this_thread::get_id()) % 1000000);
}

}  // namespace

void AddTiming(const PhaseTiming& from, PhaseTiming* to) {
  to->setup_s += from.setup_s;
  to->sampling_s += from.sampling_s;
  to->mesh_s += from.mesh_s;
  to->render_s += from.render_s;
  to->background_s += from.background_s;
  to->gl_s += from.gl_s;
  to->encode_s += from.encode_s;
  to->png_s += from.png_s;
  to->json_s += from.json_s;
  to->hash_s += from.hash_s;
  to->write_s += from.write_s;
}

SampleWorker::SampleWorker(const WorkerInputs& inputs)
    : in_(inputs), renderer_(inputs.config, inputs.images),
      scratch_((fs::path(inputs.options.out_dir) / ".tmp" / ("calib." + WorkerTag() + ".yml")).string()) {
  timing_.setup_s = SecondsSince(setup_start_);
}

PhaseTiming SampleWorker::TakeTiming() { return std::exchange(timing_, PhaseTiming{}); }

SampleOutput SampleWorker::Produce(uint64_t index) {
  const bool webdataset = in_.options.layout.webdataset();
  Stopwatch watch;
  const SampledScene scene = SampleScene(in_.config, in_.gestures, in_.images.size(), index);
  timing_.sampling_s += watch.ElapsedS();
  const RenderedSample rendered = renderer_.Render(scene);
  const SampleRenderTiming& rt = renderer_.last_timing();
  timing_.mesh_s += rt.mesh_s;
  timing_.render_s += rt.render_s;
  timing_.background_s += rt.background_s;
  timing_.gl_s += rt.gl_s;
  watch.Restart();
  EncodeTiming enc;
  SampleOutput out;
  out.index = index;
  out.files = EncodeSample(scene, rendered, in_.config.output, in_.options.count, &enc);
  if (webdataset) out.files.push_back({"calib.yml", EncodeCalibration(scene.calibration, scratch_)});
  timing_.encode_s += watch.ElapsedS();
  timing_.png_s += enc.png_s;
  timing_.json_s += enc.json_s;
  if (!webdataset) {
    WriteFolder(index, scene, out.files, &out);
    out.files.clear();
  }
  return out;
}

void SampleWorker::WriteFolder(uint64_t index, const SampledScene& scene, const std::vector<EncodedFile>& files,
                               SampleOutput* out) {
  Stopwatch watch;
  double hash_s = 0.0;
  std::vector<FileEntry> entries =
      WriteSample(in_.options.out_dir, index, in_.options.count, scene.calibration, files, &hash_s);
  timing_.write_s += watch.ElapsedS() - hash_s;
  // The sample's manifest/COCO record, from the bytes just written (the same function
  // ReadSampleRecord uses), so that the serial tail does not re-read every sample.
  watch.Restart();
  const auto truth =
      std::find_if(files.begin(), files.end(), [](const EncodedFile& f) { return f.name == "truth.json"; });
  HANDFIT_CHECK(truth != files.end(), "dataset: sample " << index << " has no truth.json");
  out->record = MakeSampleRecord(index, std::move(entries), truth->bytes, in_.options.count, in_.options.layout);
  const double record_s = watch.ElapsedS();
  timing_.encode_s += hash_s + record_s;
  timing_.json_s += record_s;
  timing_.hash_s += hash_s;
}

}  // namespace handfit::dataset
