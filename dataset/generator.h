#pragma once
// Generating a dataset (or one shard of it) with J workers, each with its own OSMesa context
// (SampleRenderer): child processes of the caller (dataset/worker_process.h), or threads. Samples are independent and
// written atomically (a sample folder, or whole samples appended to a tar file), so a run killed at any moment leaves
// only complete samples, and --resume keeps them.

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>

#include "dataset/dataset_config.h"
#include "dataset/dataset_index.h"
#include "dataset/output_layout.h"

namespace handfit::dataset {

// The most samples a dataset may have: a run holds a record of every sample of its shard in memory
// (about 1 KB each, with its files' checksums) and writes them into one index, so larger counts are
// refused before any work rather than failing hours later.
inline constexpr uint64_t kMaxDatasetSamples = 10'000'000;

struct GenerateOptions {
  std::string out_dir;
  uint64_t count = 0;              // 1..kMaxDatasetSamples
  std::optional<ShardSpec> shard;  // none: the whole dataset, with manifest and annotations
  OutputLayout layout;             // folders (default) or webdataset (dataset/output_layout.h)
  int jobs = 1;
  // Each job a child process with its own OSMesa rasteriser (dataset/worker_process.h); false, or
  // when this process already made an OSMesa context: threads of this process, which share one.
  bool worker_processes = true;
  bool resume = false;
  std::string version = "unknown";
  // Progress: a bar with rate and ETA when `progress_tty`, else a plain line every
  // `progress_interval_s`.
  bool progress_tty = false;
  double progress_interval_s = 5.0;
  void Check() const;  // throws std::invalid_argument naming the option
};

// Summed over workers, seconds; wall_s is the elapsed time of the whole run.
struct PhaseTiming {
  double setup_s = 0.0;  // per worker, once: the hand mesh model and the OSMesa context
  double sampling_s = 0.0;
  double mesh_s = 0.0;
  double render_s = 0.0;      // all rendering, of which:
  double background_s = 0.0;  //   background synthesis
  double gl_s = 0.0;          //   OSMesa upload + draw + read-back
  double encode_s = 0.0;  // PNG encoding + truth.json + SHA-256, of which:
  double png_s = 0.0;     //   PNG (six images: colour conversion, filtering, zlib)
  double json_s = 0.0;    //   truth.json (bounding boxes, serialisation) and the sample's COCO record
  double hash_s = 0.0;    //   SHA-256 of every file
  double write_s = 0.0;   // files, calib.yml, rename (webdataset: appending to the tar file)
  double index_s = 0.0;   // manifest / shard index (main thread, once per run, after the workers)
  double wall_s = 0.0;
};

struct GenerateSummary {
  uint64_t generated = 0;
  uint64_t skipped = 0;  // complete before a --resume
  PhaseTiming timing;
  std::string gl_info;
  bool worker_processes = false;  // how the workers ran (GenerateOptions::worker_processes)
};

GenerateSummary GenerateDataset(const DatasetConfig& config, const GenerateOptions& options, std::ostream& log);

}  // namespace handfit::dataset
