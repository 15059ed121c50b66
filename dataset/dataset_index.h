#pragma once
// Dataset-level files: manifest.json, COCO keypoint annotations per view, shard indexes and the
// merge of shards. Everything here is a pure function of (config, seed, count, version, the
// per-sample records sorted by index), which is why a merged set of shards and a single run
// write the same bytes.
//
// Layout of a dataset folder DIR:
//   samples/<index>/...            one complete sample per folder (dataset/sample_io.h)
//   annotations/left.json, right.json   COCO keypoints, one image and one annotation per sample
//   manifest.json                  handfit.dataset/1: config, its hash, seed, version, count,
//                                  every file with its SHA-256 and size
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
#include "dataset/sample_io.h"

namespace handfit::dataset {

struct DatasetHeader {
  std::string name;
  Json config;              // ConfigToJson
  std::string config_hash;  // ConfigHash
  uint64_t seed = 0;
  uint64_t count = 0;
  std::string version;  // handfit version that wrote the files
};
DatasetHeader MakeHeader(const DatasetConfig& config, uint64_t count, const std::string& version);

struct ShardSpec {
  uint64_t index = 0;  // I, 0-based
  uint64_t count = 1;  // K
};
// Parses "I/K" (0 <= I < K); throws std::invalid_argument naming the text.
ShardSpec ParseShard(const std::string& text);
// The contiguous sample range [first, end) of shard I of K over `count` samples.
std::pair<uint64_t, uint64_t> ShardRange(uint64_t count, const ShardSpec& shard);
std::string ShardName(const ShardSpec& shard);  // "shard-00001-of-00004"

struct SampleRecord {
  uint64_t index = 0;
  std::vector<FileEntry> files;  // names relative to the sample folder, sorted, checksums.sha256 included
  std::array<Json, 2> coco;      // CocoEntriesFromTruth per view
};

// The record of a sample from its file entries (sorted, checksums.sha256 included, as
// WriteSample returns them) and the bytes of its truth.json: what ReadSampleRecord reads back
// from the folder, without reading it.
SampleRecord MakeSampleRecord(uint64_t index, std::vector<FileEntry> files, const std::string& truth_json, uint64_t count);

// Reads a complete sample folder's record (checksums.sha256 + truth.json). Throws
// std::runtime_error naming the file when something is missing or unreadable.
SampleRecord ReadSampleRecord(const std::string& dataset_dir, uint64_t index, uint64_t count);

// Writes annotations/{left,right}.json and then manifest.json. `records` must be exactly the
// indices 0..count-1 in order (std::invalid_argument otherwise).
void WriteDatasetIndex(const std::string& dataset_dir, const DatasetHeader& header, const std::vector<SampleRecord>& records);

// Writes shards/shard-I-of-K.json with the shard's records.
void WriteShardIndex(const std::string& dataset_dir,
                     const DatasetHeader& header,
                     const ShardSpec& shard,
                     const std::vector<SampleRecord>& records);

// Joins shard indexes into the dataset a single run would have written, in `out_dir`. Inputs
// are dataset folders holding shards/*.json (out_dir itself when `inputs` is empty); sample
// folders found only in an input are copied into out_dir. Throws std::invalid_argument when
// shards disagree (config hash, seed, count, version, shard count), overlap, or leave samples
// uncovered, naming the shards.
void MergeShards(const std::string& out_dir, const std::vector<std::string>& inputs, std::ostream& log);

// JSON helpers shared with verify.
Json ManifestFileJson(const std::string& path, const FileEntry& entry);

}  // namespace handfit::dataset
