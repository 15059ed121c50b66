#pragma once
// `handfit dataset verify DIR`: checks a finished dataset against its manifest.
//   - every file the manifest lists is present, has the listed size and SHA-256;
//   - every PNG decodes with the expected type and the calibration's image size, truth.json
//     parses, calib.yml reads (vision/calibration_io.h);
//   - the 3-D markers and keypoints (camera-1 frame) re-project through calib.yml onto the
//     stored 2-D points within kReprojectionTolerancePx;
//   - mask labels agree with the visibility flags: a visible marker's centre pixel carries its
//     label, a removed marker has no pixel, each marker's pixel_count equals its mask pixels, a
//     visible keypoint lies on a hand or marker pixel;
//   - each COCO image/annotation equals what the sample's truth.json implies;
//   - no sample folder exists that the manifest does not list.
// Each problem names the sample and the file.

#include <cstdint>
#include <string>
#include <vector>

namespace handfit::dataset {

inline constexpr double kReprojectionTolerancePx = 0.01;

struct VerifyProblem {
  std::string sample;  // "000123", or "" for dataset-level files
  std::string file;    // relative to the dataset folder
  std::string message;
};

struct VerifyReport {
  uint64_t samples_checked = 0;
  uint64_t files_checked = 0;
  double max_reprojection_error_px = 0.0;
  std::vector<VerifyProblem> problems;  // sorted by sample, then file
  bool ok() const { return problems.empty(); }
};

// Never throws for a damaged dataset (every damage is a problem); throws std::invalid_argument
// only for bad arguments (jobs < 1).
VerifyReport VerifyDataset(const std::string& dataset_dir, int jobs = 1);

}  // namespace handfit::dataset
