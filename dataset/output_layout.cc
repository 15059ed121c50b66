#include "dataset/output_layout.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/check.h"
#include "dataset/sample_io.h"

namespace handfit::dataset {
namespace {

std::string ZeroPadded(uint64_t value, size_t width) {
  const std::string s = std::to_string(value);
  return std::string(s.size() < width ? width - s.size() : 0, '0') + s;
}

}  // namespace

const char* OutputFormatName(OutputFormat format) {
  return format == OutputFormat::kWebDataset ? "webdataset" : "folders";
}

OutputFormat ParseOutputFormat(const std::string& text) {
  if (text == "folders") return OutputFormat::kFolders;
  if (text == "webdataset") return OutputFormat::kWebDataset;
  throw std::invalid_argument("--format: expected folders or webdataset, got '" + text + "'");
}

void OutputLayout::Check() const {
  if (webdataset()) {
    HANDFIT_CHECK(samples_per_tar >= 1, "--samples-per-tar must be at least 1, got " << samples_per_tar);
  } else {
    HANDFIT_CHECK(samples_per_tar == 0, "--samples-per-tar applies to --format webdataset only");
  }
}

uint64_t DefaultSamplesPerTar(const DatasetConfig& config) {
  double pixels = 0;
  for (const auto& [w, h] : config.rig.resolutions) pixels = std::max(pixels, static_cast<double>(w) * h);
  return static_cast<uint64_t>(std::max(1.0, std::floor(kTargetTarBytes / (kSampleBytesPerPixel * pixels))));
}

ShardSpec ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  HANDFIT_CHECK(slash != std::string::npos && slash > 0 && slash + 1 < text.size(),
                "--shard: expected I/K (e.g. 0/4), got " << Quoted(text));
  ShardSpec s;
  try {
    size_t used_i = 0, used_k = 0;
    const long long i = std::stoll(text.substr(0, slash), &used_i);
    const long long k = std::stoll(text.substr(slash + 1), &used_k);
    HANDFIT_CHECK(used_i == slash && used_k == text.size() - slash - 1, "--shard: expected I/K, got " << Quoted(text));
    HANDFIT_CHECK(k >= 1 && i >= 0 && i < k, "--shard: need 0 <= I < K, got " << Quoted(text));
    s.index = static_cast<uint64_t>(i);
    s.count = static_cast<uint64_t>(k);
  } catch (const std::logic_error& e) {
    if (dynamic_cast<const std::invalid_argument*>(&e) && std::string(e.what()).find("--shard") != std::string::npos) throw;
    throw std::invalid_argument("--shard: expected I/K with integers, got '" + text + "'");
  }
  return s;
}

std::pair<uint64_t, uint64_t> ShardRange(uint64_t total, const ShardSpec& shard) {
  // Written so that total * I does not overflow for any realistic total.
  auto bound = [&](uint64_t i) { return total / shard.count * i + (total % shard.count) * i / shard.count; };
  return {bound(shard.index), bound(shard.index + 1)};
}

std::string ShardName(const ShardSpec& shard) {
  return "shard-" + ZeroPadded(shard.index, 5) + "-of-" + ZeroPadded(shard.count, 5);
}

std::pair<uint64_t, uint64_t> ShardSampleRange(uint64_t count, const ShardSpec& shard, const OutputLayout& layout) {
  if (!layout.webdataset()) {
    HANDFIT_CHECK(shard.count <= count,
                  "--shard " << shard.index << "/" << shard.count << " has more shards than samples (" << count << ")");
    return ShardRange(count, shard);
  }
  const uint64_t tars = TarCount(count, layout);
  HANDFIT_CHECK(shard.count <= tars, "--shard " << shard.index << "/" << shard.count << ": with --format webdataset the "
                                                << shard.count << " shards split the tar files, and " << count
                                                << " samples at " << layout.samples_per_tar << " per tar make only "
                                                << tars << " (lower --samples-per-tar or use fewer shards)");
  const auto [first_tar, end_tar] = ShardRange(tars, shard);
  return {TarSampleRange(first_tar, count, layout).first, TarSampleRange(end_tar - 1, count, layout).second};
}

uint64_t TarCount(uint64_t count, const OutputLayout& layout) {
  return (count + layout.samples_per_tar - 1) / layout.samples_per_tar;
}

std::pair<uint64_t, uint64_t> TarSampleRange(uint64_t tar, uint64_t count, const OutputLayout& layout) {
  const uint64_t first = tar * layout.samples_per_tar;
  return {std::min(first, count), std::min(first + layout.samples_per_tar, count)};
}

std::string TarRelPath(uint64_t tar, uint64_t count, const OutputLayout& layout) {
  return "webdataset/" + SampleDirName(tar, TarCount(count, layout)) + ".tar";
}

std::string TarIndexRelPath(uint64_t tar, uint64_t count, const OutputLayout& layout) {
  return "webdataset/" + SampleDirName(tar, TarCount(count, layout)) + ".index.json";
}

std::string TarMemberName(uint64_t index, uint64_t count, const std::string& file) {
  return SampleDirName(index, count) + "." + file;
}

}  // namespace handfit::dataset
