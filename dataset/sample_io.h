#pragma once
// One dataset sample on disk. Folder samples/<index, zero-padded>/ holds
//   left.png, right.png              RGB, 8-bit sRGB
//   left_depth.png, right_depth.png  16-bit depth along camera z: value = round(depth_mm *
//                                    depth_units_per_mm) (default 10: 0.1 mm), 0 = background
//   left_mask.png, right_mask.png    8-bit labels: 0 background (and occluders), 1 hand, 2..8 marker 0..6
//   truth.json                       handfit.dataset-truth/1 (docs/datasets.md)
//   calib.yml                        OpenCV FileStorage, cv::stereoCalibrate names (vision/calibration_io.h)
//   checksums.sha256                 "<sha256>  <file>" for the eight files above (sha256sum -c format)
// A sample is written into <dataset>/.tmp/<index>.<pid>.<thread>/ and renamed to its final name
// when complete: a folder under samples/ is always complete.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "core/json_io.h"
#include "dataset/dataset_config.h"
#include "dataset/output_layout.h"
#include "dataset/png_codec.h"
#include "dataset/sample_renderer.h"
#include "dataset/scene_sampler.h"

namespace handfit::dataset {

inline constexpr std::array<const char*, 2> kViewNames = {"left", "right"};

// The files of a sample folder besides checksums.sha256, sorted by name.
const std::vector<std::string>& SampleFileNames();

// "000123": the index zero-padded to max(6, digits of count - 1).
std::string SampleDirName(uint64_t index, uint64_t count);
// "samples/000123".
std::string SampleRelDir(uint64_t index, uint64_t count);

struct FileEntry {
  std::string name;  // relative to the sample folder (manifest: to the dataset root)
  std::string sha256;
  uint64_t bytes = 0;
  uint64_t offset = 0;  // webdataset: where the member's data starts in its tar file; folders: 0
};

struct EncodedFile {
  std::string name;
  std::string bytes;
};

// Wall time of EncodeSample / WriteSample, seconds.
struct EncodeTiming {
  double png_s = 0.0;
  double json_s = 0.0;
  double hash_s = 0.0;
};

// The truth.json object of a rendered sample.
Json SampleTruthToJson(const SampledScene& scene, const RenderedSample& rendered, uint64_t count);

// Encodes every file of the sample except calib.yml (written by OpenCV FileStorage straight to
// its file by WriteSample). `png_compression` is the deflate level of the RGB images; the depth
// and mask images use DeflateLevelForRuns of it (dataset/png_codec.h).
std::vector<EncodedFile> EncodeSample(const SampledScene& scene,
                                      const RenderedSample& rendered,
                                      const OutputConfig& output,
                                      uint64_t count,
                                      EncodeTiming* timing);

// Writes the sample folder atomically (temporary folder + rename) under `dataset_dir` and
// returns the file entries sorted by name, calib.yml and checksums.sha256 included (what
// ReadSampleRecord reads back). An existing final folder is replaced. Throws std::runtime_error when a file cannot be written.
std::vector<FileEntry> WriteSample(const std::string& dataset_dir,
                                   uint64_t index,
                                   uint64_t count,
                                   const StereoCalibration& calibration,
                                   const std::vector<EncodedFile>& files,
                                   double* hash_s);

// The COCO image and annotation objects of one view of a sample, from its truth.json:
// {"image": {...}, "annotation": {...}}. Ids are index + 1 (COCO tools treat id 0 as "none").
// File names are relative to the dataset folder (folders layout) or tar member names with the
// tar file in "tar" (webdataset layout).
Json CocoEntriesFromTruth(const Json& truth, int view, uint64_t count, const OutputLayout& layout);

// The COCO "categories" list: one category "hand" with the 28 keypoints (21 hand keypoints, then
// the seven markers) and the skeleton (1-based keypoint indices, COCO style).
Json CocoCategories();
// The 28 keypoint names.
const std::vector<std::string>& CocoKeypointNames();

// Reads a complete sample's file entries from its checksums.sha256 (verify recomputes them).
std::vector<FileEntry> ReadSampleChecksums(const std::string& sample_dir);

// The bytes of calib.yml as WriteSample writes it (vision/calibration_io.h writes files only:
// written to `scratch_path`, read back and removed). Throws std::runtime_error on a write error.
std::string EncodeCalibration(const StereoCalibration& calibration, const std::string& scratch_path);

std::string ReadFileBytes(const std::string& path);  // throws std::runtime_error naming the file

}  // namespace handfit::dataset
