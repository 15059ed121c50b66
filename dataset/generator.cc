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
#include "dataset/sample_worker.h"
#include "dataset/scene_sampler.h"
#include "dataset/webdataset_io.h"
#include "dataset/worker_process.h"
#include "renderer/renderer.h"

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
void RunWorker(const WorkerInputs& inputs, RunPlan* plan, Shared* shared) {
  try {
    SampleWorker worker(inputs);
    {
      std::lock_guard<std::mutex> lock(shared->mutex);
      if (shared->gl_info.empty()) shared->gl_info = worker.GlInfo();
    }
    const bool webdataset = inputs.options.layout.webdataset();
    while (!shared->failed) {
      const size_t k = shared->next++;
      if (k >= plan->todo.size()) break;
      if (webdataset) {
        std::unique_lock<std::mutex> lock(shared->mutex);
        shared->changed.wait(lock, [&] { return shared->failed || k < shared->written + shared->window; });
        if (shared->failed) break;
      }
      SampleOutput out = worker.Produce(plan->todo[k]);
      if (webdataset) {
        std::lock_guard<std::mutex> lock(shared->mutex);
        shared->ready.emplace(k, std::move(out.files));
        shared->changed.notify_all();
      } else {
        plan->records[out.index - plan->first] = std::move(out.record);
      }
      ++shared->done;
    }
    std::lock_guard<std::mutex> lock(shared->mutex);
    AddTiming(worker.TakeTiming(), &shared->timing);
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

struct WorkersResult {
  uint64_t done = 0;
  PhaseTiming timing;
  std::string gl_info;
};

// The workers as threads of this process, sharing its OSMesa rasteriser.
WorkersResult RunThreads(const WorkerInputs& inputs, int jobs, RunPlan* plan, Progress* progress) {
  Shared shared;
  shared.window = 4 * static_cast<size_t>(jobs);
  shared.workers_running = jobs;
  std::vector<std::thread> threads;
  threads.reserve(static_cast<size_t>(jobs));
  for (int j = 0; j < jobs; ++j) threads.emplace_back(RunWorker, std::cref(inputs), plan, &shared);
  RunMainLoop(inputs.options, plan, &shared, progress);
  for (std::thread& t : threads) t.join();
  if (shared.error) std::rethrow_exception(shared.error);
  return {shared.done, shared.timing, shared.gl_info};
}

// The workers as child processes (dataset/worker_process.h); this thread writes the tar files.
WorkersResult RunProcesses(const WorkerInputs& inputs, int jobs, RunPlan* plan, Progress* progress) {
  std::optional<TarSequencer> tars;
  if (inputs.options.layout.webdataset()) tars.emplace(inputs.options, plan);
  std::map<size_t, std::vector<EncodedFile>> ready;  // delivered, waiting for earlier samples
  size_t written = 0;
  const size_t window = 4 * static_cast<size_t>(jobs);
  PhaseTiming writer_timing;
  WorkerProcessHooks hooks;
  hooks.may_assign = [&](size_t k) { return !tars || k < written + window; };
  hooks.on_result = [&](size_t k, SampleOutput out) {
    if (!tars) {
      plan->records[out.index - plan->first] = std::move(out.record);
      return;
    }
    ready.emplace(k, std::move(out.files));
    for (auto it = ready.find(written); it != ready.end(); it = ready.find(written)) {
      AddTiming(tars->Write(written, it->second), &writer_timing);
      ready.erase(it);
      ++written;
    }
  };
  hooks.on_tick = [&](uint64_t done) { progress->Update(done, false); };
  WorkerProcessSummary s = RunWorkerProcesses(inputs, plan->todo, jobs, hooks);
  HANDFIT_CHECK(!tars || written == plan->todo.size(),
                "dataset: " << plan->todo.size() - written << " samples were rendered but not written");
  AddTiming(writer_timing, &s.timing);
  return {s.done, s.timing, s.gl_info};
}

// After a failed run: no half-written sample stays in .tmp, and a run that produced nothing
// leaves neither empty folders nor a run record that would ask for --resume.
void CleanUpFailedRun(const GenerateOptions& options, const RunPlan& plan, const fs::path& state_file,
                      bool state_file_existed, bool root_existed) {
  const fs::path root(options.out_dir);
  std::error_code ec;
  RemoveLeftovers(root, plan.first, plan.end);
  fs::remove(root / ".tmp", ec);  // only when empty
  if (state_file_existed || CountExisting(options, plan.first, plan.end) > 0) return;
  fs::remove(state_file, ec);
  fs::remove(root / (options.layout.webdataset() ? "webdataset" : "samples"), ec);
  if (!root_existed) fs::remove(root, ec);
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
  const bool root_existed = fs::exists(root);
  fs::create_directories(root / (options.layout.webdataset() ? "webdataset" : "samples"));
  fs::create_directories(root / ".tmp");

  RunPlan plan;
  std::tie(plan.first, plan.end) = ShardSampleRange(options.count, shard, options.layout);
  // What this run produces; --resume checks that it is the same dataset.
  const fs::path state_file = root / (".run-" + (options.shard ? ShardName(shard) : std::string("all")) + ".json");
  const bool state_file_existed = fs::exists(state_file);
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
  // Worker processes need a process without OSMesa (a fork copies no rasteriser threads).
  const bool processes = options.worker_processes && !OsMesaUsedInProcess();
  if (processes) DefaultSampleMeshModel();  // built once here; every child inherits it
  Progress progress(log, plan.end - plan.first, plan.skipped, options.progress_tty, options.progress_interval_s);
  const WorkerInputs inputs{config, options, gestures, images};
  WorkersResult workers;
  try {
    if (!plan.todo.empty())
      workers = processes ? RunProcesses(inputs, jobs, &plan, &progress) : RunThreads(inputs, jobs, &plan, &progress);
  } catch (...) {
    CleanUpFailedRun(options, plan, state_file, state_file_existed, root_existed);
    throw;
  }
  progress.Update(workers.done, true);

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
  PhaseTiming timing = workers.timing;
  timing.index_s = SecondsSince(t0);
  std::error_code ec;
  fs::remove(root / ".tmp", ec);  // only when empty
  timing.wall_s = SecondsSince(wall_start);
  GenerateSummary summary;
  summary.generated = workers.done;
  summary.skipped = plan.skipped;
  summary.timing = timing;
  summary.gl_info = workers.gl_info;
  summary.worker_processes = processes;
  return summary;
}

}  // namespace handfit::dataset
