#pragma once
// Dataset-level files: manifest.json, COCO keypoint annotations per view, shard indexes and the
// merge of shards. Everything here is a pure function of (config, seed, count, version, the
// per-sample records sorted by index), which is why a merged set of shards and a single run
// write the same bytes.
//
// Layout of a dataset folder DIR:
//   samples/<index>/...            folders layout: one complete sample per folder (dataset/sample_io.h)
//   webdataset/<t>.tar, .index.json  webdataset layout: tar files and their indexes (dataset/webdataset_io.h)
//   annotations/left.json, right.json   COCO keypoints, one image and one annotation per sample
//   manifest.json                  handfit.dataset/1: config, its hash, seed, version, count, layout,
//                                  every file (folders) or tar file (webdataset) with its SHA-256 and size
//   shards/shard-<I>-of-<K>.json   handfit.dataset-shard/1, written by `--shard I/K` runs
//   .run-<I>-of-<K>.json           what a run is producing (checked by --resume)
//   .tmp/                          samples being written

#include <array>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "dataset/dataset_config.h"
#include "dataset/output_layout.h"
#include "dataset/sample_io.h"

namespace handfit::dataset {

struct DatasetHeader {
  std::string name;
  Json config;              // ConfigToJson
  std::string config_hash;  // ConfigHash
  uint64_t seed = 0;
  uint64_t count = 0;
  std::string version;  // handfit version that wrote the files
  OutputLayout layout;
};
DatasetHeader MakeHeader(const DatasetConfig& config, uint64_t count, const std::string& version,
                         const OutputLayout& layout);

struct SampleRecord {
  uint64_t index = 0;
  // Names relative to the sample folder, sorted; folders: checksums.sha256 included;
  // webdataset: the tar members' files, with their data offsets.
  std::vector<FileEntry> files;
  std::array<Json, 2> coco;  // CocoEntriesFromTruth per view
};

// A finished tar file of the webdataset layout.
struct TarEntry {
  uint64_t tar = 0;              // t
  uint64_t first = 0, end = 0;   // its samples
  FileEntry file;                // name: path relative to the dataset folder
  FileEntry index;               // its index file
};

// The record of a sample from its file entries (sorted, checksums.sha256 included, as
// WriteSample returns them) and the bytes of its truth.json: what ReadSampleRecord reads back
// from the folder, without reading it.
SampleRecord MakeSampleRecord(uint64_t index,
                              std::vector<FileEntry> files,
                              const std::string& truth_json,
                              uint64_t count,
                              const OutputLayout& layout);

// Reads a complete sample folder's record (checksums.sha256 + truth.json). Throws
// std::runtime_error naming the file when something is missing or unreadable.
SampleRecord ReadSampleRecord(const std::string& dataset_dir, uint64_t index, uint64_t count);

// Writes annotations/{left,right}.json and then manifest.json. `records` must be exactly the
// indices 0..count-1 in order, and `tars` (webdataset) exactly the tar files 0..T-1
// (std::invalid_argument otherwise).
void WriteDatasetIndex(const std::string& dataset_dir,
                       const DatasetHeader& header,
                       const std::vector<SampleRecord>& records,
                       const std::vector<TarEntry>& tars);

// Writes shards/shard-I-of-K.json with the shard's records (and tar files).
void WriteShardIndex(const std::string& dataset_dir,
                     const DatasetHeader& header,
                     const ShardSpec& shard,
                     const std::vector<SampleRecord>& records,
                     const std::vector<TarEntry>& tars);

// Joins shard indexes into the dataset a single run would have written, in `out_dir`. Inputs
// are dataset folders holding shards/*.json (out_dir itself when `inputs` is empty); sample
// folders or tar files (and their indexes) found only in an input are copied into out_dir.
// Throws std::invalid_argument when shards disagree (config hash, seed, count, version, layout,
// shard count), overlap, or leave samples uncovered, naming the shards.
void MergeShards(const std::string& out_dir, const std::vector<std::string>& inputs, std::ostream& log);

// JSON helpers shared with verify.
Json ManifestFileJson(const std::string& path, const FileEntry& entry);
// The layout a manifest or shard index records ("layout", "samples_per_tar"; folders when absent).
// Throws std::invalid_argument naming `where` and the key.
OutputLayout LayoutFromJson(const Json& j, const std::string& where);

}  // namespace handfit::dataset
