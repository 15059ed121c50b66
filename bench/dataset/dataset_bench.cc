// Dataset generation throughput at 640x480 with 1 and 2 jobs (the targets: >= 20
// stereo samples/s with 2 jobs, >= 1.7x from 1 to 2 jobs), with the worker time split into
// sampling, mesh, rendering, encoding and writing. Runs the real pipeline (OSMesa rendering,
// PNG encoding, files on disk) on the default config.
//
//   build/bin/dataset_bench [--benchmark_filter=...]   (HANDFIT_BENCH_COUNT=N samples per run, default 40)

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

void BM_GenerateDataset(benchmark::State& state) {
  if (!OsMesaAvailable()) {
    state.SkipWithError("no OSMesa context");
    return;
  }
  const int jobs = static_cast<int>(state.range(0));
  const int compression = static_cast<int>(state.range(1));
  DatasetConfig config = LoadDatasetConfig(DefaultConfigPath());
  config.output.png_compression = compression;
  const uint64_t count = BenchCount();
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "handfit_dataset_bench";
  GenerateSummary summary;
  uint64_t total = 0;
  for (auto _ : state) {
    std::filesystem::remove_all(out);
    GenerateOptions options;
    options.out_dir = out.string();
    options.count = count;
    options.jobs = jobs;
    options.version = "bench";
    std::ostringstream log;
    summary = GenerateDataset(config, options, log);
    total += summary.generated;
  }
  std::filesystem::remove_all(out);
  const PhaseTiming& t = summary.timing;
  const double n = static_cast<double>(summary.generated);
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(total), benchmark::Counter::kIsRate);
  state.counters["sampling_ms"] = 1e3 * t.sampling_s / n;
  state.counters["mesh_ms"] = 1e3 * t.mesh_s / n;
  state.counters["render_ms"] = 1e3 * t.render_s / n;
  state.counters["gl_ms"] = 1e3 * t.gl_s / n;
  state.counters["background_ms"] = 1e3 * t.background_s / n;
  state.counters["encode_ms"] = 1e3 * t.encode_s / n;
  state.counters["png_ms"] = 1e3 * t.png_s / n;
  state.counters["write_ms"] = 1e3 * t.write_s / n;
  state.counters["index_ms"] = 1e3 * t.index_s;
}
// Args: jobs, PNG compression level (1 = the default config's choice; 6 = zlib's default).
BENCHMARK(BM_GenerateDataset)
    ->ArgNames({"jobs", "png_level"})
    ->Args({1, 1})
    ->Args({2, 1})
    ->Args({2, 6})
    ->Args({2, 0})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace handfit::dataset

BENCHMARK_MAIN();
