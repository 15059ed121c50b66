#include "dataset/generator.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cmath>
#include <exception>
#include <filesystem>
#include <iomanip>
#include <mutex>
#include <optional>
#include <ostream>
#include <sstream>
#include <thread>
#include <vector>

#include "core/check.h"
#include "dataset/sample_io.h"
#include "dataset/sample_renderer.h"
#include "dataset/scene_sampler.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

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
    const double elapsed = Seconds(start_);
    if (!final && Seconds(last_) < (tty_ ? 0.2 : interval_s_)) return;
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
  return {{"config_hash", header.config_hash},
          {"seed", header.seed},
          {"count", header.count},
          {"version", header.version},
          {"shard", {shard.index, shard.count}}};
}

}  // namespace

void GenerateOptions::Check() const {
  HANDFIT_CHECK(!out_dir.empty(), "dataset: --out is required");
  HANDFIT_CHECK(count >= 1, "dataset: --count must be at least 1, got " << count);
  HANDFIT_CHECK(jobs >= 1 && jobs <= 256, "dataset: --jobs must be in 1..256, got " << jobs);
  if (shard) HANDFIT_CHECK(shard->count <= count, "dataset: --shard " << shard->index << "/" << shard->count << " has more shards than samples (" << count << ")");
}

GenerateSummary GenerateDataset(const DatasetConfig& config, const GenerateOptions& options, std::ostream& log) {
  options.Check();
  const auto wall_start = Clock::now();
  const ShardSpec shard = options.shard.value_or(ShardSpec{});
  const auto [first, end] = ShardRange(options.count, shard);
  const DatasetHeader header = MakeHeader(config, options.count, options.version);
  const fs::path root(options.out_dir);
  fs::create_directories(root / "samples");

  // What this run produces; --resume checks that it is the same dataset.
  const fs::path state_file = root / (".run-" + (options.shard ? ShardName(shard) : std::string("all")) + ".json");
  const Json state = RunStateJson(header, shard);
  std::vector<uint64_t> todo;
  uint64_t skipped = 0;
  for (uint64_t i = first; i < end; ++i) {
    if (fs::is_directory(root / SampleRelDir(i, options.count))) {
      ++skipped;
    } else {
      todo.push_back(i);
    }
  }
  if (options.resume) {
    if (fs::exists(state_file)) {
      const Json previous = ReadJsonFile(state_file.string());
      HANDFIT_CHECK(previous == state, "dataset --resume: '" << options.out_dir << "' holds a different run ("
                                                            << previous.dump() << "), this one is " << state.dump());
    } else {
      HANDFIT_CHECK(skipped == 0, "dataset --resume: '" << options.out_dir << "' has samples but no run record "
                                                        << state_file.filename().string());
    }
  } else {
    HANDFIT_CHECK(skipped == 0 && !fs::exists(state_file),
                  "dataset: '" << options.out_dir << "' already holds samples of this range (" << skipped
                               << "); pass --resume to continue, or choose an empty folder");
  }
  WriteJsonFile(state_file.string(), state);
  // Leftovers of killed runs for this range (other shards' in-flight samples are left alone).
  if (fs::is_directory(root / ".tmp")) {
    for (const auto& e : fs::directory_iterator(root / ".tmp")) {
      const std::string name = e.path().filename().string();
      try {
        const uint64_t index = std::stoull(name.substr(0, name.find('.')));
        if (index >= first && index < end) fs::remove_all(e.path());
      } catch (const std::exception&) {
      }
    }
  }
  if (skipped > 0) log << "resuming: " << skipped << " of " << end - first << " samples already complete\n";

  const GestureLibrary gestures = LoadGestureLibrary(config.pose);
  const std::vector<std::string> images = config.background.image_weight > 0
                                              ? ListBackgroundImages(config.background.image_dir_resolved)
                                              : std::vector<std::string>{};
  const int jobs = static_cast<int>(std::min<uint64_t>(options.jobs, std::max<size_t>(todo.size(), 1)));

  std::vector<std::optional<SampleRecord>> records(todo.size());  // [position in todo]
  std::atomic<size_t> next{0};
  std::atomic<uint64_t> done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mutex;
  std::condition_variable workers_changed;  // a worker finished (or failed)
  int workers_running = 0;
  PhaseTiming timing;
  std::string gl_info;
  auto worker = [&]() {
    try {
      PhaseTiming local;
      const auto setup_start = Clock::now();
      SampleRenderer renderer(config, images);
      local.setup_s = Seconds(setup_start);
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (gl_info.empty()) gl_info = renderer.GlInfo();
      }
      while (!failed) {
        const size_t k = next++;
        if (k >= todo.size()) break;
        const uint64_t index = todo[k];
        auto t0 = Clock::now();
        const SampledScene scene = SampleScene(config, gestures, images.size(), index);
        local.sampling_s += Seconds(t0);
        const RenderedSample rendered = renderer.Render(scene);
        local.mesh_s += renderer.last_timing().mesh_s;
        local.render_s += renderer.last_timing().render_s;
        local.background_s += renderer.last_timing().background_s;
        local.gl_s += renderer.last_timing().gl_s;
        t0 = Clock::now();
        EncodeTiming enc;
        const std::vector<EncodedFile> files = EncodeSample(scene, rendered, config.output, options.count, &enc);
        local.encode_s += Seconds(t0);
        t0 = Clock::now();
        double hash_s = 0.0;
        std::vector<FileEntry> entries =
            WriteSample(options.out_dir, index, options.count, scene.calibration, files, &hash_s);
        local.write_s += Seconds(t0) - hash_s;
        // The sample's manifest/COCO record, from the bytes just written (the same function
        // ReadSampleRecord uses), so that the serial tail does not re-read every sample.
        t0 = Clock::now();
        const auto truth = std::find_if(files.begin(), files.end(), [](const EncodedFile& f) { return f.name == "truth.json"; });
        HANDFIT_CHECK(truth != files.end(), "dataset: sample " << index << " has no truth.json");
        records[k] = MakeSampleRecord(index, std::move(entries), truth->bytes, options.count);
        const double record_s = Seconds(t0);
        local.encode_s += hash_s + record_s;
        local.png_s += enc.png_s;
        local.json_s += enc.json_s + record_s;
        local.hash_s += hash_s;
        ++done;
      }
      std::lock_guard<std::mutex> lock(mutex);
      timing.setup_s += local.setup_s;
      timing.sampling_s += local.sampling_s;
      timing.mesh_s += local.mesh_s;
      timing.render_s += local.render_s;
      timing.background_s += local.background_s;
      timing.gl_s += local.gl_s;
      timing.encode_s += local.encode_s;
      timing.png_s += local.png_s;
      timing.json_s += local.json_s;
      timing.hash_s += local.hash_s;
      timing.write_s += local.write_s;
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!error) error = std::current_exception();
      failed = true;
    }
    std::lock_guard<std::mutex> lock(mutex);
    --workers_running;
    workers_changed.notify_all();
  };
  Progress progress(log, end - first, skipped, options.progress_tty, options.progress_interval_s);
  std::vector<std::thread> threads;
  if (!todo.empty()) {
    workers_running = jobs;
    for (int j = 0; j < jobs; ++j) threads.emplace_back(worker);
  }
  // Progress every 50 ms; woken at once when the last worker ends, so that the run's wall time
  // does not include up to one polling interval after the last sample.
  {
    std::unique_lock<std::mutex> lock(mutex);
    while (workers_running > 0) {
      workers_changed.wait_for(lock, std::chrono::milliseconds(50), [&] { return workers_running == 0; });
      if (workers_running == 0) break;
      lock.unlock();
      progress.Update(done, false);
      lock.lock();
    }
  }
  for (std::thread& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  progress.Update(done, true);

  const auto t0 = Clock::now();
  // Samples rendered by this run have their record in memory; those of an earlier run
  // (--resume) are read back from their folders.
  std::vector<SampleRecord> all_records;
  all_records.reserve(end - first);
  size_t k = 0;
  for (uint64_t i = first; i < end; ++i) {
    if (k < todo.size() && todo[k] == i) {
      HANDFIT_CHECK(records[k].has_value(), "dataset: sample " << i << " was not written");
      all_records.push_back(std::move(*records[k]));
      ++k;
    } else {
      all_records.push_back(ReadSampleRecord(options.out_dir, i, options.count));
    }
  }
  if (options.shard) {
    WriteShardIndex(options.out_dir, header, shard, all_records);
  } else {
    WriteDatasetIndex(options.out_dir, header, all_records);
  }
  timing.index_s = Seconds(t0);
  std::error_code ec;
  fs::remove(root / ".tmp", ec);  // only when empty
  timing.wall_s = Seconds(wall_start);
  GenerateSummary summary;
  summary.generated = done;
  summary.skipped = skipped;
  summary.timing = timing;
  summary.gl_info = gl_info;
  return summary;
}

}  // namespace handfit::dataset
