// Dataset generation throughput at 640x480 with 1 and 2 jobs in the same run (the issue's
// targets: >= 20 stereo samples/s with 2 jobs, >= 1.7x from 1 to 2 jobs), with the worker time
// split into sampling, mesh, rendering (background, GL), encoding (PNG, JSON, SHA-256) and
// writing. Runs the real pipeline (OSMesa rendering, PNG encoding, files on disk) on the
// default config with its varying parts pinned: every sample is 640x480
// (rig.resolutions = [[640, 480]]), and the RGB multisampling and PNG level are the benchmark's
// arguments (the default config: msaa 0, level 1).
//
//   build/bin/dataset_bench [--benchmark_filter=...]   (HANDFIT_BENCH_COUNT=N samples per run, default 40)
//
// Each benchmark prints a table (ms per sample of worker time, summed over workers, so with
// 2 jobs a phase that runs in parallel costs wall time / 2) and the 1 -> 2 jobs ratio, with
// the load average at the start and end. Numbers measured while other processes compete for
// the two cores are pessimistic.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>

#include <benchmark/benchmark.h>

#include "dataset/dataset_config.h"
#include "dataset/generator.h"
#include "renderer/renderer.h"

namespace handfit::dataset {
namespace {

uint64_t BenchCount() {
  const char* env = std::getenv("HANDFIT_BENCH_COUNT");
  return env ? std::stoull(env) : 40;
}

double LoadAverage1() {
  double load[1] = {0.0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

GenerateSummary RunOnce(const DatasetConfig& config, int jobs, uint64_t count) {
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "handfit_dataset_bench";
  std::filesystem::remove_all(out);
  GenerateOptions options;
  options.out_dir = out.string();
  options.count = count;
  options.jobs = jobs;
  options.version = "bench";
  std::ostringstream log;
  const GenerateSummary summary = GenerateDataset(config, options, log);
  std::filesystem::remove_all(out);
  return summary;
}

double Rate(const GenerateSummary& s) { return s.generated / std::max(s.timing.wall_s, 1e-9); }

void PrintSplit(const char* label, const GenerateSummary& s) {
  const PhaseTiming& t = s.timing;
  const double ms = 1e3 / static_cast<double>(std::max<uint64_t>(s.generated, 1));
  std::printf(
      "  %-7s %6.2f samples/s | ms/sample: sampling %.2f  mesh %.2f  render %.1f (background %.1f, gl %.1f)  "
      "encode %.1f (png %.1f, json+record %.1f, sha256 %.2f)  write %.1f | index %.1f ms once\n",
      label, Rate(s), ms * t.sampling_s, ms * t.mesh_s, ms * t.render_s, ms * t.background_s, ms * t.gl_s,
      ms * t.encode_s, ms * t.png_s, ms * t.json_s, ms * t.hash_s, ms * t.write_s, 1e3 * t.index_s);
}

// Args: RGB MSAA samples (0 = off, the default config's choice), PNG level (1 = the default).
void BM_DatasetJobs1And2(benchmark::State& state) {
  if (!OsMesaAvailable()) {
    state.SkipWithError("no OSMesa context");
    return;
  }
  DatasetConfig config = LoadDatasetConfig(DefaultConfigPath());
  config.rig.resolutions = {{640, 480}};
  config.render.msaa_samples = static_cast<int>(state.range(0));
  config.output.png_compression = static_cast<int>(state.range(1));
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
  PrintSplit("jobs 1", one);
  PrintSplit("jobs 2", two);
  std::printf("  1 -> 2 jobs: %.2fx (target >= 1.7x); jobs 2: %.2f samples/s (target >= 20)\n", ratio, Rate(two));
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
    ->Args({4, 1})
    ->Args({0, 6})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace handfit::dataset

BENCHMARK_MAIN();
