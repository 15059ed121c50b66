// Dataset generation throughput at 640x480 with 1 and 2 jobs and in both output formats (the
// targets: >= 50 stereo samples/s with 2 jobs, >= 1.8x from 1 to 2 jobs, anti-aliased edges on),
// with the worker time split into sampling, mesh, rendering (background, GL), encoding (PNG,
// JSON, SHA-256) and writing. Runs the real pipeline (OSMesa rendering, PNG encoding, files on
// disk) on the default config with its varying parts pinned: every sample is 640x480
// (rig.resolutions = [[640, 480]]), and the RGB multisampling and PNG level are the benchmark's
// arguments (the default config: msaa 4, level 1).
//
//   build/bin/dataset_bench [--benchmark_filter=...]
//     HANDFIT_BENCH_COUNT=N  samples per run (default 40)
//     HANDFIT_BENCH_PAIRS=P  pairs of BM_DatasetJobsPaired (default 10)
//     HANDFIT_BENCH_THREADS=1  workers as threads of this process, not child processes
//
// BM_DatasetFormatsPaired makes P pairs of 2-job runs, folders and webdataset, interleaved the
// same way, and prints the median webdataset / folders ratio.
//
// BM_DatasetJobsPaired (the default config) settles the 1 -> 2 jobs ratio: after one unmeasured
// warm-up run it makes P pairs of (1-job run, 2-job run) on the same samples, interleaved in this
// process, the order alternating (1 then 2, 2 then 1, ...) so that a drift of the machine's speed
// favours neither, and prints every pair, the MEDIAN ratio with its min/max and the median
// samples/s of each job count. BM_DatasetJobs1And2 makes one pair per config (msaa 2 and 4,
// PNG level 6): a single pair's ratio moves by +-10 % from run to run, so quote the paired one.
//
// Both print the split in ms per sample of worker time, summed over workers (so with 2 jobs a
// phase that runs in parallel costs wall time / 2), and the load average at the start and end.
// Numbers measured while other processes compete for the two cores are pessimistic.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <sys/resource.h>
#include <vector>

#include <benchmark/benchmark.h>

#include "dataset/dataset_config.h"
#include "dataset/generator.h"

namespace handfit::dataset {
namespace {

uint64_t EnvCount(const char* name, uint64_t fallback) {
  const char* env = std::getenv(name);
  return env ? std::max<uint64_t>(std::stoull(env), 1) : fallback;
}
uint64_t BenchCount() { return EnvCount("HANDFIT_BENCH_COUNT", 40); }
uint64_t BenchPairs() { return EnvCount("HANDFIT_BENCH_PAIRS", 10); }
// HANDFIT_BENCH_THREADS=1: the workers as threads of this process (GenerateOptions::worker_processes).
bool BenchThreads() {
  const char* env = std::getenv("HANDFIT_BENCH_THREADS");
  return env != nullptr && std::string(env) == "1";
}
const char* WorkerMode() { return BenchThreads() ? "threads" : "processes"; }

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Sums the runs' worker times and sample counts (wall_s too, so Rate() of the sum is the
// pooled rate).
void Accumulate(const GenerateSummary& run, GenerateSummary* sum) {
  PhaseTiming& t = sum->timing;
  const PhaseTiming& r = run.timing;
  sum->generated += run.generated;
  t.setup_s += r.setup_s;
  t.sampling_s += r.sampling_s;
  t.mesh_s += r.mesh_s;
  t.render_s += r.render_s;
  t.background_s += r.background_s;
  t.gl_s += r.gl_s;
  t.encode_s += r.encode_s;
  t.png_s += r.png_s;
  t.json_s += r.json_s;
  t.hash_s += r.hash_s;
  t.write_s += r.write_s;
  t.index_s += r.index_s;
  t.wall_s += r.wall_s;
}

double LoadAverage1() {
  double load[1] = {0.0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

// The process's resource use during one run (all threads, llvmpipe's rasteriser threads included).
struct ProcessUsage {
  double cpu_s = 0.0;          // user + system
  double minor_faults = 0.0;   // page faults served without I/O (first touch of heap pages)
  double context_switches = 0.0;  // voluntary (waits, locks) + involuntary (preempted)
};

// This process and its reaped children (the worker processes of finished runs).
ProcessUsage UsageNow() {
  ProcessUsage p;
  for (const int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    getrusage(who, &u);
    p.cpu_s += u.ru_utime.tv_sec + 1e-6 * u.ru_utime.tv_usec + u.ru_stime.tv_sec + 1e-6 * u.ru_stime.tv_usec;
    p.minor_faults += static_cast<double>(u.ru_minflt);
    p.context_switches += static_cast<double>(u.ru_nvcsw + u.ru_nivcsw);
  }
  return p;
}

ProcessUsage operator-(const ProcessUsage& a, const ProcessUsage& b) {
  return {a.cpu_s - b.cpu_s, a.minor_faults - b.minor_faults, a.context_switches - b.context_switches};
}

GenerateSummary RunOnce(const DatasetConfig& config, int jobs, uint64_t count, ProcessUsage* usage = nullptr,
                        const OutputLayout& layout = OutputLayout{}) {
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "handfit_dataset_bench";
  std::filesystem::remove_all(out);
  GenerateOptions options;
  options.out_dir = out.string();
  options.count = count;
  options.jobs = jobs;
  options.layout = layout;
  options.version = "bench";
  options.worker_processes = !BenchThreads();
  std::ostringstream log;
  const ProcessUsage before = UsageNow();
  const GenerateSummary summary = GenerateDataset(config, options, log);
  if (summary.worker_processes == BenchThreads())
    throw std::runtime_error("dataset_bench: the workers ran as the other kind");
  if (usage) *usage = UsageNow() - before;
  std::filesystem::remove_all(out);
  return summary;
}

double Rate(const GenerateSummary& s) { return s.generated / std::max(s.timing.wall_s, 1e-9); }

// `runs`: how many runs `s` sums (setup, idle and index are printed per run).
void PrintSplit(const char* label, const GenerateSummary& s, int jobs, double runs = 1.0) {
  const PhaseTiming& t = s.timing;
  const double ms = 1e3 / static_cast<double>(std::max<uint64_t>(s.generated, 1));
  const double busy_s = t.sampling_s + t.mesh_s + t.render_s + t.encode_s + t.write_s;
  // Worker-thread time not spent on samples: waiting for the last sample of the other worker,
  // thread start/join, the index tail (main thread, all workers gone).
  const double idle_s = jobs * t.wall_s - busy_s - t.setup_s;
  std::printf(
      "  %-7s %6.2f samples/s | ms/sample: sampling %.2f  mesh %.2f  render %.1f (background %.1f, gl %.1f)  "
      "encode %.1f (png %.1f, json+record %.1f, sha256 %.2f)  write %.1f | ms per run: setup %.0f (all workers), "
      "idle %.0f (all workers), index %.1f\n",
      label, Rate(s), ms * t.sampling_s, ms * t.mesh_s, ms * t.render_s, ms * t.background_s, ms * t.gl_s,
      ms * t.encode_s, ms * t.png_s, ms * t.json_s, ms * t.hash_s, ms * t.write_s, 1e3 * t.setup_s / runs,
      1e3 * idle_s / runs, 1e3 * t.index_s / runs);
}

// The unmeasured first run (first-touch page faults, the file cache, the hand mesh model), which
// also finds out whether OSMesa works here: worker processes need a process without an OSMesa
// context, so OsMesaAvailable() (which makes one) cannot ask.
bool WarmUp(const DatasetConfig& config, int jobs, benchmark::State* state) {
  try {
    RunOnce(config, jobs, std::min<uint64_t>(BenchCount(), 10));
    return true;
  } catch (const std::exception& e) {
    state->SkipWithError(e.what());
    return false;
  }
}

DatasetConfig BenchConfig(const benchmark::State& state) {
  DatasetConfig config = LoadDatasetConfig(DefaultConfigPath());
  config.rig.resolutions = {{640, 480}};
  config.render.msaa_samples = static_cast<int>(state.range(0));
  config.output.png_compression = static_cast<int>(state.range(1));
  return config;
}

// Args: RGB MSAA samples (4, the default config's choice), PNG level (1 = the default).
void BM_DatasetJobsPaired(benchmark::State& state) {
  const DatasetConfig config = BenchConfig(state);
  if (!WarmUp(config, 1, &state)) return;
  const uint64_t count = BenchCount();
  const uint64_t pairs = BenchPairs();
  std::vector<double> rate1, rate2, ratio, cpu1, cpu2, cores1, cores2;
  GenerateSummary sum1, sum2;
  const double load_before = LoadAverage1();
  std::printf(
      "dataset_bench paired: 640x480, msaa %d, png level %d, %llu pairs of %llu samples per run, workers as %s, "
      "load average %.2f\n",
      config.render.msaa_samples, config.output.png_compression, static_cast<unsigned long long>(pairs),
      static_cast<unsigned long long>(count), WorkerMode(), load_before);
  std::fflush(stdout);
  for (auto _ : state) {
    for (uint64_t p = 0; p < pairs; ++p) {
      const bool one_first = p % 2 == 0;
      GenerateSummary one, two;
      ProcessUsage use1, use2;
      if (one_first) {
        one = RunOnce(config, 1, count, &use1);
        two = RunOnce(config, 2, count, &use2);
      } else {
        two = RunOnce(config, 2, count, &use2);
        one = RunOnce(config, 1, count, &use1);
      }
      rate1.push_back(Rate(one));
      rate2.push_back(Rate(two));
      ratio.push_back(rate2.back() / std::max(rate1.back(), 1e-9));
      Accumulate(one, &sum1);
      Accumulate(two, &sum2);
      const double n1 = static_cast<double>(std::max<uint64_t>(one.generated, 1));
      const double n2 = static_cast<double>(std::max<uint64_t>(two.generated, 1));
      cpu1.push_back(1e3 * use1.cpu_s / n1);
      cpu2.push_back(1e3 * use2.cpu_s / n2);
      cores1.push_back(use1.cpu_s / std::max(one.timing.wall_s, 1e-9));
      cores2.push_back(use2.cpu_s / std::max(two.timing.wall_s, 1e-9));
      std::printf(
          "  pair %2llu (%s): jobs 1 %6.2f/s  jobs 2 %6.2f/s  ratio %.2fx | cpu ms/sample %.1f / %.1f, cores busy %.2f / %.2f, "
          "gl ms/sample %.1f / %.1f, page faults/sample %.0f / %.0f, ctx switches/sample %.0f / %.0f | load %.2f\n",
          static_cast<unsigned long long>(p + 1), one_first ? "1,2" : "2,1", rate1.back(), rate2.back(), ratio.back(),
          cpu1.back(), cpu2.back(), cores1.back(), cores2.back(), 1e3 * one.timing.gl_s / n1, 1e3 * two.timing.gl_s / n2,
          use1.minor_faults / n1, use2.minor_faults / n2, use1.context_switches / n1, use2.context_switches / n2,
          LoadAverage1());
      std::fflush(stdout);
    }
  }
  const double load_after = LoadAverage1();
  const double median_ratio = Median(ratio);
  const double median1 = Median(rate1), median2 = Median(rate2);
  std::printf("  split over all pairs (pooled):\n");
  PrintSplit("jobs 1", sum1, 1, static_cast<double>(pairs));
  PrintSplit("jobs 2", sum2, 2, static_cast<double>(pairs));
  std::printf("  median samples/s: jobs 1 %.2f (min %.2f, max %.2f), jobs 2 %.2f (min %.2f, max %.2f)\n", median1,
              *std::min_element(rate1.begin(), rate1.end()), *std::max_element(rate1.begin(), rate1.end()), median2,
              *std::min_element(rate2.begin(), rate2.end()), *std::max_element(rate2.begin(), rate2.end()));
  // With 2 cores, 2 jobs can at best run 2 / (cpu per sample with 2 jobs) samples/s; a 1-job run
  // that already keeps more than one core busy (llvmpipe rasterises a draw on its own threads)
  // lowers the ratio's ceiling to 2 x wall / cpu.
  std::printf("  median cpu ms/sample: jobs 1 %.1f, jobs 2 %.1f; median cores busy: jobs 1 %.2f, jobs 2 %.2f; "
              "ceiling of the ratio on 2 idle cores = 2 / (jobs-1 cores busy x cpu2/cpu1) = %.2fx\n",
              Median(cpu1), Median(cpu2), Median(cores1), Median(cores2),
              2.0 / std::max(Median(cores1) * Median(cpu2) / std::max(Median(cpu1), 1e-9), 1e-9));
  std::printf("  1 -> 2 jobs: median %.2fx (min %.2fx, max %.2fx over %zu pairs; target >= 1.8x: %s); "
              "jobs 2 median %.2f samples/s (target >= 50: %s); load average %.2f -> %.2f\n",
              median_ratio, *std::min_element(ratio.begin(), ratio.end()), *std::max_element(ratio.begin(), ratio.end()),
              ratio.size(), median_ratio >= 1.8 ? "met" : "missed", median2, median2 >= 50 ? "met" : "missed",
              load_before, load_after);
  if (std::max(load_before, load_after) > 1.5)
    std::printf("  WARNING: load average above 1.5: the ratio is not meaningful. With the kernel's autogroup\n"
                "  scheduling (/proc/sys/kernel/sched_autogroup_enabled) each busy session gets an equal share\n"
                "  of the cores whatever its thread count, so a second job adds no CPU time; measure idle.\n");
  std::fflush(stdout);
  state.counters["jobs1_per_s"] = median1;
  state.counters["jobs2_per_s"] = median2;
  state.counters["ratio"] = median_ratio;
  state.counters["ratio_min"] = *std::min_element(ratio.begin(), ratio.end());
  state.counters["ratio_max"] = *std::max_element(ratio.begin(), ratio.end());
  state.counters["load"] = load_after;
}
BENCHMARK(BM_DatasetJobsPaired)
    ->ArgNames({"msaa", "png_level"})
    ->Args({4, 1})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

// One pair per config. Args: RGB MSAA samples, PNG level.
void BM_DatasetJobs1And2(benchmark::State& state) {
  const DatasetConfig config = BenchConfig(state);
  if (!WarmUp(config, 1, &state)) return;
  const uint64_t count = BenchCount();
  GenerateSummary one, two;
  const double load_before = LoadAverage1();
  for (auto _ : state) {
    one = RunOnce(config, 1, count);
    two = RunOnce(config, 2, count);
  }
  const double load_after = LoadAverage1();
  const double ratio = Rate(two) / std::max(Rate(one), 1e-9);
  std::printf("dataset_bench: 640x480, msaa %d, png level %d, %llu samples per run, load average %.2f -> %.2f\n",
              config.render.msaa_samples, config.output.png_compression, static_cast<unsigned long long>(count),
              load_before, load_after);
  PrintSplit("jobs 1", one, 1);
  PrintSplit("jobs 2", two, 2);
  std::printf("  1 -> 2 jobs: %.2fx (target >= 1.8x); jobs 2: %.2f samples/s (target >= 50)\n", ratio, Rate(two));
  std::fflush(stdout);
  state.counters["jobs1_per_s"] = Rate(one);
  state.counters["jobs2_per_s"] = Rate(two);
  state.counters["ratio"] = ratio;
  state.counters["load"] = load_after;
}
BENCHMARK(BM_DatasetJobs1And2)
    ->ArgNames({"msaa", "png_level"})
    ->Args({0, 1})
    ->Args({2, 1})
    ->Args({4, 6})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

// 2-job runs in the folders and webdataset formats, interleaved. Args: as BM_DatasetJobsPaired.
void BM_DatasetFormatsPaired(benchmark::State& state) {
  const DatasetConfig config = BenchConfig(state);
  if (!WarmUp(config, 2, &state)) return;
  const uint64_t count = BenchCount();
  const uint64_t pairs = BenchPairs();
  OutputLayout webdataset;
  webdataset.format = OutputFormat::kWebDataset;
  webdataset.samples_per_tar = std::max<uint64_t>(count / 2, 1);  // two tar files per run
  std::vector<double> folders_rate, tar_rate, ratio;
  GenerateSummary folders_sum, tar_sum;
  const double load_before = LoadAverage1();
  std::printf("dataset_bench formats: 640x480, msaa %d, 2 jobs, %llu pairs of %llu samples, load average %.2f\n",
              config.render.msaa_samples, static_cast<unsigned long long>(pairs), static_cast<unsigned long long>(count),
              load_before);
  for (auto _ : state) {
    for (uint64_t p = 0; p < pairs; ++p) {
      GenerateSummary folders, tars;
      if (p % 2 == 0) {
        folders = RunOnce(config, 2, count);
        tars = RunOnce(config, 2, count, nullptr, webdataset);
      } else {
        tars = RunOnce(config, 2, count, nullptr, webdataset);
        folders = RunOnce(config, 2, count);
      }
      folders_rate.push_back(Rate(folders));
      tar_rate.push_back(Rate(tars));
      ratio.push_back(tar_rate.back() / std::max(folders_rate.back(), 1e-9));
      Accumulate(folders, &folders_sum);
      Accumulate(tars, &tar_sum);
      std::printf("  pair %2llu: folders %6.2f/s  webdataset %6.2f/s  ratio %.2fx | load %.2f\n",
                  static_cast<unsigned long long>(p + 1), folders_rate.back(), tar_rate.back(), ratio.back(), LoadAverage1());
      std::fflush(stdout);
    }
  }
  std::printf("  split over all pairs (pooled):\n");
  PrintSplit("folders", folders_sum, 2, static_cast<double>(pairs));
  PrintSplit("wds", tar_sum, 2, static_cast<double>(pairs));
  std::printf("  webdataset / folders: median %.2fx (min %.2fx, max %.2fx); median samples/s folders %.2f, webdataset %.2f; "
              "load average %.2f -> %.2f\n",
              Median(ratio), *std::min_element(ratio.begin(), ratio.end()), *std::max_element(ratio.begin(), ratio.end()),
              Median(folders_rate), Median(tar_rate), load_before, LoadAverage1());
  std::fflush(stdout);
  state.counters["folders_per_s"] = Median(folders_rate);
  state.counters["webdataset_per_s"] = Median(tar_rate);
  state.counters["ratio"] = Median(ratio);
}
BENCHMARK(BM_DatasetFormatsPaired)
    ->ArgNames({"msaa", "png_level"})
    ->Args({4, 1})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace handfit::dataset

BENCHMARK_MAIN();
