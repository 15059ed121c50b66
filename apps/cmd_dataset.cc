// handfit dataset: generate synthetic stereo hand datasets (sharded, resumable), merge shards,
// verify a dataset. docs/datasets.md.

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "apps/commands.h"
#include "core/check.h"
#include "core/parse_number.h"
#include "dataset/dataset_config.h"
#include "dataset/dataset_index.h"
#include "dataset/generator.h"
#include "dataset/verify.h"
#include "handfit_version.h"  // generated at build time (cmake/WriteGitDescribe.cmake)

namespace handfit::cli {
namespace {

struct DatasetArgs {
  std::string config = dataset::DefaultConfigPath();
  std::string count;  // parsed by ParseUnsigned: CLI11 would wrap "-5" to 2^64 - 5
  std::string out;
  std::string shard;
  std::string format = "folders";
  std::string samples_per_tar;  // "": dataset::DefaultSamplesPerTar
  int jobs = 1;
  bool resume = false;
  std::string seed;  // "": the config's
  bool timing = false;
  double progress_interval_s = 5.0;
};

struct MergeArgs {
  std::string out;
  std::vector<std::string> inputs;
  int jobs = 1;
};

struct VerifyArgs {
  std::string dir;
  int jobs = 1;
};

void PrintTiming(const dataset::GenerateSummary& s, int jobs) {
  const dataset::PhaseTiming& t = s.timing;
  const double n = static_cast<double>(std::max<uint64_t>(s.generated, 1));
  const double busy = t.sampling_s + t.mesh_s + t.render_s + t.encode_s + t.write_s;  // render_s includes its parts
  std::cout << std::fixed << std::setprecision(2);
  std::cout << "timing: " << s.generated << " samples in " << t.wall_s << " s wall with " << jobs << " jobs = "
            << s.generated / std::max(t.wall_s, 1e-9) << " samples/s\n";
  auto line = [&](const char* name, double v) {
    std::cout << "  " << std::left << std::setw(10) << name << std::right << std::setw(9) << 1e3 * v / n
              << " ms/sample (" << std::setw(5) << (busy > 0 ? 100 * v / busy : 0.0) << "% of worker time)\n";
  };
  std::cout << "  setup     " << std::setw(9) << 1e3 * t.setup_s << " ms (once per worker: OSMesa context, and the hand mesh model on first use; summed)\n";
  line("sampling", t.sampling_s);
  line("mesh", t.mesh_s);
  line("rendering", t.render_s);
  line("  backgr.", t.background_s);
  line("  gl", t.gl_s);
  line("encoding", t.encode_s);
  line("  png", t.png_s);
  line("  json", t.json_s);
  line("  sha256", t.hash_s);
  line("writing", t.write_s);
  std::cout << "  index      " << std::setw(9) << t.index_s << " s (manifest/annotations, once)\n";
  if (!s.gl_info.empty()) std::cout << "  renderer: " << s.gl_info << "\n";
}

void RunGenerate(const DatasetArgs& args) {
  HANDFIT_CHECK(!args.count.empty(), "dataset: --count is required");
  const uint64_t count = ParseUnsigned(args.count, "dataset: --count", dataset::kMaxDatasetSamples);
  dataset::DatasetConfig config = dataset::LoadDatasetConfig(args.config);
  if (!args.seed.empty()) config.seed = ParseUnsigned(args.seed, "dataset: --seed");
  dataset::GenerateOptions options;
  options.out_dir = args.out;
  options.count = count;
  if (!args.shard.empty()) options.shard = dataset::ParseShard(args.shard);
  options.layout.format = dataset::ParseOutputFormat(args.format);
  if (options.layout.webdataset()) {
    options.layout.samples_per_tar = args.samples_per_tar.empty()
                                         ? dataset::DefaultSamplesPerTar(config)
                                         : ParseUnsigned(args.samples_per_tar, "dataset: --samples-per-tar");
  } else {
    HANDFIT_CHECK(args.samples_per_tar.empty(), "dataset: --samples-per-tar applies to --format webdataset only");
  }
  options.jobs = args.jobs;
  options.resume = args.resume;
  options.version = HANDFIT_GIT_DESCRIBE;
  options.progress_tty = ::isatty(STDERR_FILENO) != 0;
  options.progress_interval_s = args.progress_interval_s;
  const dataset::GenerateSummary summary = dataset::GenerateDataset(config, options, std::cerr);
  std::cout << "wrote " << summary.generated << " samples";
  if (summary.skipped > 0) std::cout << " (" << summary.skipped << " were already complete)";
  std::cout << " to " << args.out;
  if (options.shard) std::cout << " as shard " << options.shard->index << "/" << options.shard->count
                               << " (join the shards with `handfit dataset merge`)";
  // The achieved rate: samples rendered by this run over its whole wall time (worker start-up
  // and the manifest included).
  std::cout << " in " << std::fixed << std::setprecision(2) << summary.timing.wall_s << " s: "
            << summary.generated / std::max(summary.timing.wall_s, 1e-9) << " samples/s with " << args.jobs
            << (args.jobs == 1 ? " job" : " jobs") << "\n";
  if (args.timing) PrintTiming(summary, args.jobs);
}

void PrintProblems(const dataset::VerifyReport& report) {
  for (const auto& p : report.problems)
    std::cout << "problem: " << (p.sample.empty() ? std::string("dataset") : "sample " + p.sample) << ": " << p.file << ": "
              << p.message << "\n";
}

void RunVerify(const VerifyArgs& args) {
  const dataset::VerifyReport report = dataset::VerifyDataset(args.dir, args.jobs);
  PrintProblems(report);
  std::cout << "verify: " << report.samples_checked << " samples, " << report.files_checked << " files, max re-projection error "
            << std::scientific << std::setprecision(2) << report.max_reprojection_error_px << " px: "
            << (report.ok() ? "OK" : std::to_string(report.problems.size()) + " problems") << "\n";
  if (!report.ok()) throw std::runtime_error("dataset verify: " + std::to_string(report.problems.size()) + " problems in " + args.dir);
}

// Merges, then verifies the merged dataset as `dataset verify` does: a shard with a corrupt file
// must not become a dataset that looks whole. On problems the new manifest is removed again.
void RunMerge(const MergeArgs& args) {
  std::ostringstream log;
  dataset::MergeShards(args.out, args.inputs, log);
  const dataset::VerifyReport report = dataset::VerifyDataset(args.out, args.jobs);
  if (!report.ok()) {
    PrintProblems(report);
    std::error_code error;
    std::filesystem::remove(std::filesystem::path(args.out) / "manifest.json", error);
    throw std::runtime_error("dataset merge: the merged dataset has " + std::to_string(report.problems.size()) +
                             " problems (listed above); no manifest was written to " + args.out);
  }
  std::cout << log.str() << "verified " << report.samples_checked << " samples, " << report.files_checked
            << " files: OK\n";
}

}  // namespace

void RegisterDatasetCommand(CLI::App& app) {
  auto args = std::make_shared<DatasetArgs>();
  CLI::App* cmd = app.add_subcommand(
      "dataset", "Generate a synthetic stereo hand dataset (sharded, resumable); `merge` joins shards, `verify` checks one");
  cmd->add_option("--config", args->config, "dataset config (handfit.dataset-config/1 JSON, scenes/datasets/)")
      ->capture_default_str();
  cmd->add_option("--count", args->count, "number of samples in the whole dataset (all shards)");
  cmd->add_option("--out", args->out, "output folder");
  cmd->add_option("--shard", args->shard, "I/K: produce shard I (0-based) of K; join with `handfit dataset merge`");
  cmd->add_option("--format", args->format,
                  "folders (one folder per sample) or webdataset (tar files of whole samples, ~1 GB each, + index)")
      ->capture_default_str();
  cmd->add_option("--samples-per-tar", args->samples_per_tar,
                  "webdataset: samples per tar file (default: ~1 GB at the config's largest resolution)");
  cmd->add_option("--jobs,-j", args->jobs, "worker threads, one OSMesa context each")->capture_default_str();
  cmd->add_flag("--resume", args->resume, "continue an interrupted run in --out (complete samples are kept)");
  cmd->add_option("--seed", args->seed, "override the config's seed (an integer in [0, 2^64 - 1])");
  cmd->add_flag("--timing", args->timing, "print samples/s and the time split (sampling, mesh, rendering, encoding, writing)");
  cmd->add_option("--progress-interval", args->progress_interval_s,
                  "seconds between plain progress lines when stderr is not a terminal")
      ->capture_default_str();

  auto merge = std::make_shared<MergeArgs>();
  CLI::App* merge_cmd = cmd->add_subcommand("merge", "Join shard outputs into the dataset a single run would have written");
  merge_cmd->add_option("--out", merge->out, "dataset folder to write (manifest, annotations; samples copied if needed)")
      ->required();
  merge_cmd->add_option("inputs", merge->inputs, "folders holding shards/*.json (default: --out itself)");
  merge_cmd->add_option("--jobs,-j", merge->jobs, "threads for verifying the merged dataset")->capture_default_str();
  merge_cmd->callback([merge] { RunMerge(*merge); });

  auto verify = std::make_shared<VerifyArgs>();
  CLI::App* verify_cmd = cmd->add_subcommand("verify", "Check a dataset: files, checksums, re-projection, masks, annotations");
  verify_cmd->add_option("dir", verify->dir, "dataset folder")->required();
  verify_cmd->add_option("--jobs,-j", verify->jobs, "threads")->capture_default_str();
  verify_cmd->callback([verify] { RunVerify(*verify); });

  cmd->callback([cmd, args] {
    if (!cmd->get_subcommands().empty()) return;  // merge / verify ran
    HANDFIT_CHECK(!args->out.empty(), "dataset: --out is required");
    RunGenerate(*args);
  });
}

}  // namespace handfit::cli
