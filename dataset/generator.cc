#include "dataset/generator.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <ostream>
#include <sstream>
#include <thread>
#include <unistd.h>
#include <vector>

#include "core/check.h"
#include "core/stopwatch.h"
#include "dataset/sample_io.h"
#include "dataset/sample_renderer.h"
#include "dataset/scene_sampler.h"
#include "dataset/webdataset_io.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "--:--";
  const auto total = static_cast<long long>(std::lround(s));
  std::ostringstream out;
  if (total >= 3600) out << total / 3600 << ":";
  out << std::setw(2) << std::setfill('0') << (total / 60) % 60 << ":" << std::setw(2) << total % 60;
  return out.str();
}

class Progress {
 public:
  Progress(std::ostream& out, uint64_t total, uint64_t already, bool tty, double interval_s)
      : out_(out), total_(total), already_(already), tty_(tty), interval_s_(interval_s), start_(Clock::now()), last_(start_) {}

  void Update(uint64_t done_now, bool final) {
    const double elapsed = SecondsSince(start_);
    if (!final && SecondsSince(last_) < (tty_ ? 0.2 : interval_s_)) return;
    last_ = Clock::now();
    const uint64_t done = already_ + done_now;
    const double rate = elapsed > 0 ? done_now / elapsed : 0.0;
    const double eta = rate > 0 ? (total_ - done) / rate : NAN;
    const double fraction = total_ > 0 ? static_cast<double>(done) / total_ : 1.0;
    std::ostringstream line;
    line << std::fixed << std::setprecision(1);
    if (tty_) {
      constexpr int kWidth = 30;
      const int filled = static_cast<int>(fraction * kWidth);
      line << "\r[" << std::string(filled, '#') << std::string(kWidth - filled, '.') << "] " << done << "/" << total_ << " "
           << std::setw(5) << 100 * fraction << "%  " << rate << " samples/s  ETA " << FormatDuration(eta) << "   ";
      if (final) line << "\n";
    } else {
      line << "progress: " << done << "/" << total_ << " samples (" << 100 * fraction << "%), " << rate
           << " samples/s, elapsed " << FormatDuration(elapsed) << ", ETA " << FormatDuration(final ? 0.0 : eta) << "\n";
    }
    out_ << line.str() << std::flush;
  }

 private:
  std::ostream& out_;
  uint64_t total_, already_;
  bool tty_;
  double interval_s_;
  Clock::time_point start_, last_;
};

Json RunStateJson(const DatasetHeader& header, const ShardSpec& shard) {
  Json j = {{"config_hash", header.config_hash},
            {"seed", header.seed},
            {"count", header.count},
            {"version", header.version},
            {"shard", {shard.index, shard.count}},
            {"layout", OutputFormatName(header.layout.format)}};
  if (header.layout.webdataset()) j["samples_per_tar"] = header.layout.samples_per_tar;
  return j;
}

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

// A per-thread name part for temporary files: "<pid>.<thread>".
std::string ThreadTag() {
  return StrCat(::getpid(), ".", std::hash<std::thread::id>{}(std::this_thread::get_id()) % 1000000);
}

// What a run does: its samples, the ones still to render, and what earlier runs left.
struct RunPlan {
  uint64_t first = 0, end = 0;
  std::vector<uint64_t> todo;  // ascending
  uint64_t skipped = 0;        // complete before this run
  std::vector<std::optional<SampleRecord>> records;  // [index - first]
  // webdataset: finished tar files, and writers of partial ones an earlier run left (--resume)
  std::vector<TarEntry> tars;
  std::map<uint64_t, std::unique_ptr<TarFileWriter>> writers;
};

// The records of tar file `tar`'s samples, in order.
std::vector<SampleRecord> TarRecords(const RunPlan& plan, uint64_t first, uint64_t end) {
  std::vector<SampleRecord> out;
  for (uint64_t i = first; i < end; ++i) {
    HANDFIT_CHECK(plan.records[i - plan.first].has_value(), "dataset: sample " << i << " has no record");
    out.push_back(*plan.records[i - plan.first]);
  }
  return out;
}

void PlanFolders(const GenerateOptions& options, RunPlan* plan) {
  const fs::path root(options.out_dir);
  for (uint64_t i = plan->first; i < plan->end; ++i) {
    if (fs::is_directory(root / SampleRelDir(i, options.count))) {
      ++plan->skipped;
    } else {
      plan->todo.push_back(i);
    }
  }
}

// Complete tar files are read back; partial ones (--resume) keep their complete samples.
void PlanWebDataset(const GenerateOptions& options, RunPlan* plan) {
  const OutputLayout& layout = options.layout;
  const uint64_t first_tar = plan->first / layout.samples_per_tar;
  const uint64_t end_tar = plan->end == plan->first ? first_tar : (plan->end - 1) / layout.samples_per_tar + 1;
  for (uint64_t t = first_tar; t < end_tar; ++t) {
    const auto [first, end] = TarSampleRange(t, options.count, layout);
    std::vector<SampleRecord> done;
    if (TarFileComplete(options.out_dir, t, options.count, layout)) {
      plan->tars.push_back(ReadCompleteTar(options.out_dir, t, options.count, layout, &done));
    } else if (fs::exists(TarPartialPath(options.out_dir, t, options.count, layout))) {
      plan->writers[t] = std::make_unique<TarFileWriter>(options.out_dir, t, options.count, layout, options.resume, &done);
    }
    for (SampleRecord& r : done) {
      plan->records[r.index - plan->first] = std::move(r);
      ++plan->skipped;
    }
    for (uint64_t i = first; i < end; ++i)
      if (!plan->records[i - plan->first]) plan->todo.push_back(i);
    auto it = plan->writers.find(t);
    if (it != plan->writers.end() && it->second->next_index() == end) {  // every sample was already in it
      plan->tars.push_back(it->second->Finish(TarRecords(*plan, first, end)));
      plan->writers.erase(it);
    }
  }
}

// How many samples of [first, end) the folder already holds (a partly written tar file counts
// as one).
uint64_t CountExisting(const GenerateOptions& options, uint64_t first, uint64_t end) {
  const fs::path root(options.out_dir);
  uint64_t existing = 0;
  if (!options.layout.webdataset()) {
    for (uint64_t i = first; i < end; ++i) existing += fs::is_directory(root / SampleRelDir(i, options.count));
    return existing;
  }
  for (uint64_t i = first; i < end; i += options.layout.samples_per_tar) {
    const uint64_t t = i / options.layout.samples_per_tar;
    const auto [tar_first, tar_end] = TarSampleRange(t, options.count, options.layout);
    if (TarFileComplete(options.out_dir, t, options.count, options.layout)) existing += tar_end - tar_first;
    if (fs::exists(TarPartialPath(options.out_dir, t, options.count, options.layout))) ++existing;
  }
  return existing;
}

// Checks that --resume (or its absence) fits what the folder holds, then records this run.
void CheckAndRecordRun(const GenerateOptions& options, const Json& state, const fs::path& state_file, uint64_t existing) {
  if (options.resume) {
    if (fs::exists(state_file)) {
      const Json previous = ReadJsonFile(state_file.string());
      HANDFIT_CHECK(previous == state, "dataset --resume: '" << options.out_dir << "' holds a different run ("
                                                            << previous.dump() << "), this one is " << state.dump());
    } else {
      HANDFIT_CHECK(existing == 0, "dataset --resume: '" << options.out_dir << "' has samples but no run record "
                                                         << state_file.filename().string());
    }
  } else {
    HANDFIT_CHECK(existing == 0 && !fs::exists(state_file),
                  "dataset: '" << options.out_dir << "' already holds samples of this range (" << existing
                               << "); pass --resume to continue, or choose an empty folder");
  }
  WriteJsonFile(state_file.string(), state);
}

// Removes what killed runs left in .tmp for this range (other shards' in-flight samples stay).
void RemoveLeftovers(const fs::path& root, uint64_t first, uint64_t end) {
  if (!fs::is_directory(root / ".tmp")) return;
  for (const auto& e : fs::directory_iterator(root / ".tmp")) {
    const std::string name = e.path().filename().string();
    try {
      const uint64_t index = std::stoull(name.substr(0, name.find('.')));
      if (index >= first && index < end) fs::remove_all(e.path());
    } catch (const std::exception&) {
    }
  }
}

// The state the workers and the main thread share.
struct Shared {
  std::mutex mutex;
  std::condition_variable changed;  // a sample is ready, the write cursor moved, or a worker ended
  std::atomic<size_t> next{0};      // position in todo of the next sample to render
  std::atomic<uint64_t> done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  int workers_running = 0;
  PhaseTiming timing;
  std::string gl_info;
  // webdataset: encoded samples waiting for the writer, by position in todo, and the writer's
  // position (workers stay within `window` samples ahead of it, to bound the memory)
  std::map<size_t, std::vector<EncodedFile>> ready;
  size_t written = 0;
  size_t window = 0;
  void Fail() {
    std::lock_guard<std::mutex> lock(mutex);
    if (!error) error = std::current_exception();
    failed = true;
    changed.notify_all();
  }
};

// One worker thread: renders, encodes and (folders) writes samples until todo is exhausted.
void RunWorker(const DatasetConfig& config, const GenerateOptions& options, const GestureLibrary& gestures,
               const std::vector<std::string>& images, RunPlan* plan, Shared* shared) {
  try {
    PhaseTiming local;
    const auto setup_start = Clock::now();
    SampleRenderer renderer(config, images);
    local.setup_s = SecondsSince(setup_start);
    {
      std::lock_guard<std::mutex> lock(shared->mutex);
      if (shared->gl_info.empty()) shared->gl_info = renderer.GlInfo();
    }
    const bool webdataset = options.layout.webdataset();
    const std::string scratch = (fs::path(options.out_dir) / ".tmp" / ("calib." + ThreadTag() + ".yml")).string();
    while (!shared->failed) {
      const size_t k = shared->next++;
      if (k >= plan->todo.size()) break;
      if (webdataset) {
        std::unique_lock<std::mutex> lock(shared->mutex);
        shared->changed.wait(lock, [&] { return shared->failed || k < shared->written + shared->window; });
        if (shared->failed) break;
      }
      const uint64_t index = plan->todo[k];
      auto t0 = Clock::now();
      const SampledScene scene = SampleScene(config, gestures, images.size(), index);
      local.sampling_s += SecondsSince(t0);
      const RenderedSample rendered = renderer.Render(scene);
      const SampleRenderTiming& rt = renderer.last_timing();
      local.mesh_s += rt.mesh_s;
      local.render_s += rt.render_s;
      local.background_s += rt.background_s;
      local.gl_s += rt.gl_s;
      t0 = Clock::now();
      EncodeTiming enc;
      std::vector<EncodedFile> files = EncodeSample(scene, rendered, config.output, options.count, &enc);
      if (webdataset) files.push_back({"calib.yml", EncodeCalibration(scene.calibration, scratch)});
      local.encode_s += SecondsSince(t0);
      local.png_s += enc.png_s;
      local.json_s += enc.json_s;
      if (webdataset) {
        std::lock_guard<std::mutex> lock(shared->mutex);
        shared->ready.emplace(k, std::move(files));
        shared->changed.notify_all();
      } else {
        t0 = Clock::now();
        double hash_s = 0.0;
        std::vector<FileEntry> entries =
            WriteSample(options.out_dir, index, options.count, scene.calibration, files, &hash_s);
        local.write_s += SecondsSince(t0) - hash_s;
        // The sample's manifest/COCO record, from the bytes just written (the same function
        // ReadSampleRecord uses), so that the serial tail does not re-read every sample.
        t0 = Clock::now();
        const auto truth =
            std::find_if(files.begin(), files.end(), [](const EncodedFile& f) { return f.name == "truth.json"; });
        HANDFIT_CHECK(truth != files.end(), "dataset: sample " << index << " has no truth.json");
        plan->records[index - plan->first] =
            MakeSampleRecord(index, std::move(entries), truth->bytes, options.count, options.layout);
        const double record_s = SecondsSince(t0);
        local.encode_s += hash_s + record_s;
        local.json_s += record_s;
        local.hash_s += hash_s;
      }
      ++shared->done;
    }
    std::lock_guard<std::mutex> lock(shared->mutex);
    AddTiming(local, &shared->timing);
  } catch (...) {
    shared->Fail();
  }
  std::lock_guard<std::mutex> lock(shared->mutex);
  --shared->workers_running;
  shared->changed.notify_all();
}

// The main thread of a webdataset run: appends the samples to their tar files in order, as the
// workers deliver them, and finishes each tar file after its last sample.
class TarSequencer {
 public:
  TarSequencer(const GenerateOptions& options, RunPlan* plan) : options_(options), plan_(plan) {}

  // Writes sample todo[position]; returns the worker time it took.
  PhaseTiming Write(size_t position, const std::vector<EncodedFile>& files) {
    const auto t0 = Clock::now();
    const uint64_t index = plan_->todo[position];
    const uint64_t tar = index / options_.layout.samples_per_tar;
    if (!writer_ || writer_tar_ != tar) Open(tar);
    PhaseTiming timing;
    double hash_s = 0.0;
    plan_->records[index - plan_->first] = writer_->Append(index, files, &hash_s);
    if (writer_->next_index() == writer_->end()) {
      const auto [first, end] = TarSampleRange(tar, options_.count, options_.layout);
      plan_->tars.push_back(writer_->Finish(TarRecords(*plan_, first, end)));
      writer_.reset();
    }
    timing.hash_s = hash_s;
    timing.encode_s = hash_s;
    timing.write_s = SecondsSince(t0) - hash_s;
    return timing;
  }

 private:
  void Open(uint64_t tar) {
    HANDFIT_CHECK(!writer_, "dataset: tar file " << writer_tar_ << " was left unfinished");
    auto it = plan_->writers.find(tar);
    if (it != plan_->writers.end()) {
      writer_ = std::move(it->second);
      plan_->writers.erase(it);
    } else {
      std::vector<SampleRecord> none;
      writer_ = std::make_unique<TarFileWriter>(options_.out_dir, tar, options_.count, options_.layout, false, &none);
    }
    writer_tar_ = tar;
  }

  const GenerateOptions& options_;
  RunPlan* plan_;
  std::unique_ptr<TarFileWriter> writer_;
  uint64_t writer_tar_ = 0;
};

// Waits for the workers while printing progress; for webdataset also writes their samples.
void RunMainLoop(const GenerateOptions& options, RunPlan* plan, Shared* shared, Progress* progress) {
  std::optional<TarSequencer> tars;
  if (options.layout.webdataset()) tars.emplace(options, plan);
  std::unique_lock<std::mutex> lock(shared->mutex);
  for (;;) {
    const auto next_ready = [&] { return tars && shared->ready.count(shared->written) > 0; };
    shared->changed.wait_for(lock, std::chrono::milliseconds(50),
                             [&] { return shared->failed || shared->workers_running == 0 || next_ready(); });
    while (!shared->failed && next_ready()) {
      const auto node = shared->ready.extract(shared->written);
      lock.unlock();
      PhaseTiming timing;
      try {
        timing = tars->Write(node.key(), node.mapped());
      } catch (...) {
        lock.lock();
        if (!shared->error) shared->error = std::current_exception();
        shared->failed = true;
        shared->changed.notify_all();
        break;
      }
      lock.lock();
      AddTiming(timing, &shared->timing);
      ++shared->written;
      shared->changed.notify_all();
    }
    const bool all_written = !tars || shared->written == plan->todo.size();
    if (shared->failed || (shared->workers_running == 0 && (all_written || !next_ready()))) break;
    lock.unlock();
    progress->Update(shared->done, false);
    lock.lock();
  }
}

}  // namespace

void GenerateOptions::Check() const {
  HANDFIT_CHECK(!out_dir.empty(), "dataset: --out is required");
  HANDFIT_CHECK(count >= 1 && count <= kMaxDatasetSamples,
                "dataset: --count " << count << " outside [1, " << kMaxDatasetSamples
                                    << "] (every sample's record is held in memory and indexed)");
  HANDFIT_CHECK(jobs >= 1 && jobs <= 256, "dataset: --jobs must be in 1..256, got " << jobs);
  layout.Check();
  if (shard) ShardSampleRange(count, *shard, layout);  // throws when K exceeds the samples or tar files
}

GenerateSummary GenerateDataset(const DatasetConfig& config, const GenerateOptions& options, std::ostream& log) {
  options.Check();
  const auto wall_start = Clock::now();
  const ShardSpec shard = options.shard.value_or(ShardSpec{});
  const DatasetHeader header = MakeHeader(config, options.count, options.version, options.layout);
  const fs::path root(options.out_dir);
  fs::create_directories(root / (options.layout.webdataset() ? "webdataset" : "samples"));
  fs::create_directories(root / ".tmp");

  RunPlan plan;
  std::tie(plan.first, plan.end) = ShardSampleRange(options.count, shard, options.layout);
  // What this run produces; --resume checks that it is the same dataset.
  const fs::path state_file = root / (".run-" + (options.shard ? ShardName(shard) : std::string("all")) + ".json");
  CheckAndRecordRun(options, RunStateJson(header, shard), state_file, CountExisting(options, plan.first, plan.end));
  RemoveLeftovers(root, plan.first, plan.end);
  plan.records.resize(plan.end - plan.first);
  if (options.layout.webdataset()) {
    PlanWebDataset(options, &plan);
  } else {
    PlanFolders(options, &plan);
  }
  if (plan.skipped > 0) log << "resuming: " << plan.skipped << " of " << plan.end - plan.first << " samples already complete\n";

  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  const std::vector<std::string> images = config.background.image_weight > 0
                                              ? ListBackgroundImages(config.background.image_dir_resolved)
                                              : std::vector<std::string>{};
  const int jobs = static_cast<int>(std::min<uint64_t>(options.jobs, std::max<size_t>(plan.todo.size(), 1)));
  Shared shared;
  shared.window = 4 * static_cast<size_t>(jobs);
  Progress progress(log, plan.end - plan.first, plan.skipped, options.progress_tty, options.progress_interval_s);
  std::vector<std::thread> threads;
  if (!plan.todo.empty()) {
    shared.workers_running = jobs;
    for (int j = 0; j < jobs; ++j) {
      threads.emplace_back(RunWorker, std::cref(config), std::cref(options), std::cref(gestures), std::cref(images), &plan,
                           &shared);
    }
  }
  RunMainLoop(options, &plan, &shared, &progress);
  for (std::thread& t : threads) t.join();
  if (shared.error) std::rethrow_exception(shared.error);
  progress.Update(shared.done, true);

  const auto t0 = Clock::now();
  // Folders: samples rendered by this run have their record in memory; those of an earlier run
  // (--resume) are read back from their folders.
  std::vector<SampleRecord> all_records;
  all_records.reserve(plan.end - plan.first);
  for (uint64_t i = plan.first; i < plan.end; ++i) {
    std::optional<SampleRecord>& r = plan.records[i - plan.first];
    all_records.push_back(r ? std::move(*r) : ReadSampleRecord(options.out_dir, i, options.count));
  }
  std::sort(plan.tars.begin(), plan.tars.end(), [](const TarEntry& a, const TarEntry& b) { return a.tar < b.tar; });
  if (options.shard) {
    WriteShardIndex(options.out_dir, header, shard, all_records, plan.tars);
  } else {
    WriteDatasetIndex(options.out_dir, header, all_records, plan.tars);
  }
  PhaseTiming timing = shared.timing;
  timing.index_s = SecondsSince(t0);
  std::error_code ec;
  fs::remove(root / ".tmp", ec);  // only when empty
  timing.wall_s = SecondsSince(wall_start);
  GenerateSummary summary;
  summary.generated = shared.done;
  summary.skipped = plan.skipped;
  summary.timing = timing;
  summary.gl_info = shared.gl_info;
  return summary;
}

}  // namespace handfit::dataset
