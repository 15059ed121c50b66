#include "dataset/dataset_index.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <ostream>

#include "core/check.h"
#include "dataset/sha256.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

constexpr char kManifestFormat[] = "handfit.dataset/1";
constexpr char kShardFormat[] = "handfit.dataset-shard/1";

Json HeaderJson(const DatasetHeader& h) {
  return {{"name", h.name},
          {"config", h.config},
          {"config_hash", h.config_hash},
          {"seed", h.seed},
          {"count", h.count},
          {"version", h.version}};
}

DatasetHeader HeaderFromJson(const Json& j, const std::string& context) {
  DatasetHeader h;
  try {
    h.name = j.at("name").get<std::string>();
    h.config = j.at("config");
    h.config_hash = j.at("config_hash").get<std::string>();
    h.seed = j.at("seed").get<uint64_t>();
    h.count = j.at("count").get<uint64_t>();
    h.version = j.at("version").get<std::string>();
  } catch (const Json::exception& e) {
    throw std::invalid_argument(context + ": malformed header: " + e.what());
  }
  return h;
}

Json RecordJson(const SampleRecord& r) {
  Json files = Json::array();
  for (const FileEntry& e : r.files) files.push_back({{"name", e.name}, {"sha256", e.sha256}, {"bytes", e.bytes}});
  return {{"index", r.index}, {"files", files}, {"coco", {r.coco[0], r.coco[1]}}};
}

SampleRecord RecordFromJson(const Json& j) {
  SampleRecord r;
  r.index = j.at("index").get<uint64_t>();
  for (const Json& f : j.at("files"))
    r.files.push_back({f.at("name").get<std::string>(), f.at("sha256").get<std::string>(), f.at("bytes").get<uint64_t>()});
  r.coco = {j.at("coco").at(0), j.at("coco").at(1)};
  return r;
}

std::string WriteAndHash(const fs::path& path, const std::string& text, FileEntry* entry) {
  WriteTextFile(path.string(), text);
  entry->sha256 = Sha256Hex(text);
  entry->bytes = text.size();
  return entry->sha256;
}

}  // namespace

DatasetHeader MakeHeader(const DatasetConfig& config, uint64_t count, const std::string& version) {
  DatasetHeader h;
  h.name = config.name;
  h.config = ConfigToJson(config);
  h.config_hash = ConfigHash(config);
  h.seed = config.seed;
  h.count = count;
  h.version = version;
  return h;
}

ShardSpec ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  HANDFIT_CHECK(slash != std::string::npos && slash > 0 && slash + 1 < text.size(),
                "--shard: expected I/K (e.g. 0/4), got '" << text << "'");
  ShardSpec s;
  try {
    size_t used_i = 0, used_k = 0;
    const long long i = std::stoll(text.substr(0, slash), &used_i);
    const long long k = std::stoll(text.substr(slash + 1), &used_k);
    HANDFIT_CHECK(used_i == slash && used_k == text.size() - slash - 1, "--shard: expected I/K, got '" << text << "'");
    HANDFIT_CHECK(k >= 1 && i >= 0 && i < k, "--shard: need 0 <= I < K, got '" << text << "'");
    s.index = static_cast<uint64_t>(i);
    s.count = static_cast<uint64_t>(k);
  } catch (const std::logic_error& e) {
    if (dynamic_cast<const std::invalid_argument*>(&e) && std::string(e.what()).find("--shard") != std::string::npos) throw;
    throw std::invalid_argument("--shard: expected I/K with integers, got '" + text + "'");
  }
  return s;
}

std::pair<uint64_t, uint64_t> ShardRange(uint64_t count, const ShardSpec& shard) {
  // Written so that count * I does not overflow for any realistic count.
  auto bound = [&](uint64_t i) { return count / shard.count * i + (count % shard.count) * i / shard.count; };
  return {bound(shard.index), bound(shard.index + 1)};
}

std::string ShardName(const ShardSpec& shard) {
  auto pad = [](uint64_t v) {
    std::string s = std::to_string(v);
    return std::string(s.size() < 5 ? 5 - s.size() : 0, '0') + s;
  };
  return "shard-" + pad(shard.index) + "-of-" + pad(shard.count);
}

SampleRecord MakeSampleRecord(uint64_t index, std::vector<FileEntry> files, const std::string& truth_json, uint64_t count) {
  SampleRecord r;
  r.index = index;
  r.files = std::move(files);
  std::sort(r.files.begin(), r.files.end(), [](const FileEntry& a, const FileEntry& b) { return a.name < b.name; });
  const Json truth = Json::parse(truth_json);
  for (int view = 0; view < 2; ++view) r.coco[view] = CocoEntriesFromTruth(truth, view, count);
  return r;
}

SampleRecord ReadSampleRecord(const std::string& dataset_dir, uint64_t index, uint64_t count) {
  const fs::path dir = fs::path(dataset_dir) / SampleRelDir(index, count);
  std::vector<FileEntry> files = ReadSampleChecksums(dir.string());
  const std::string checksums = ReadFileBytes((dir / "checksums.sha256").string());
  files.push_back({"checksums.sha256", Sha256Hex(checksums), checksums.size()});
  const std::string truth_path = (dir / "truth.json").string();
  try {
    return MakeSampleRecord(index, std::move(files), ReadFileBytes(truth_path), count);
  } catch (const Json::parse_error& e) {
    throw std::runtime_error("malformed JSON in '" + truth_path + "': " + e.what());
  }
}

Json ManifestFileJson(const std::string& path, const FileEntry& entry) {
  return {{"path", path}, {"sha256", entry.sha256}, {"bytes", entry.bytes}};
}

void WriteDatasetIndex(const std::string& dataset_dir, const DatasetHeader& header, const std::vector<SampleRecord>& records) {
  HANDFIT_CHECK(records.size() == header.count,
                "dataset index: expected " << header.count << " samples, got " << records.size());
  for (size_t i = 0; i < records.size(); ++i)
    HANDFIT_CHECK(records[i].index == i, "dataset index: record " << i << " has index " << records[i].index);
  const fs::path root(dataset_dir);
  fs::create_directories(root / "annotations");
  Json annotation_files = Json::array();
  for (int view = 0; view < 2; ++view) {
    Json images = Json::array(), annotations = Json::array();
    for (const SampleRecord& r : records) {
      images.push_back(r.coco[view].at("image"));
      annotations.push_back(r.coco[view].at("annotation"));
    }
    const std::string name = kViewNames[view];
    Json coco = {{"info",
                  {{"description", "handfit synthetic stereo hand dataset '" + header.name + "', " + name + " view"},
                   {"version", header.version},
                   {"config_hash", header.config_hash},
                   {"seed", header.seed},
                   {"count", header.count},
                   {"view", name},
                   {"keypoint_coordinates", "pixel centres at integer coordinates (OpenCV); bbox: pixel u spans [u, u+1)"}}},
                 {"licenses", Json::array()},
                 {"categories", CocoCategories()},
                 {"images", images},
                 {"annotations", annotations}};
    FileEntry entry;
    const std::string rel = "annotations/" + name + ".json";
    WriteAndHash(root / rel, coco.dump() + "\n", &entry);
    annotation_files.push_back(ManifestFileJson(rel, entry));
  }
  Json samples = Json::array();
  for (const SampleRecord& r : records) {
    Json files = Json::array();
    const std::string dir = SampleRelDir(r.index, header.count);
    for (const FileEntry& e : r.files) files.push_back(ManifestFileJson(dir + "/" + e.name, e));
    samples.push_back({{"index", r.index}, {"files", files}});
  }
  Json manifest = HeaderJson(header);
  manifest["format"] = kManifestFormat;
  manifest["hash_algorithm"] = "sha256 (OpenSSL EVP)";
  manifest["annotations"] = annotation_files;
  manifest["samples"] = samples;
  WriteTextFile((root / "manifest.json").string(), manifest.dump(1) + "\n");
}

void WriteShardIndex(const std::string& dataset_dir,
                     const DatasetHeader& header,
                     const ShardSpec& shard,
                     const std::vector<SampleRecord>& records) {
  const auto [first, end] = ShardRange(header.count, shard);
  HANDFIT_CHECK(records.size() == end - first, "shard index: expected " << end - first << " samples, got " << records.size());
  Json j = HeaderJson(header);
  j["format"] = kShardFormat;
  j["shard"] = {{"index", shard.index}, {"count", shard.count}, {"first", first}, {"end", end}};
  Json recs = Json::array();
  for (const SampleRecord& r : records) recs.push_back(RecordJson(r));
  j["records"] = recs;
  const fs::path dir = fs::path(dataset_dir) / "shards";
  fs::create_directories(dir);
  WriteTextFile((dir / (ShardName(shard) + ".json")).string(), j.dump() + "\n");
}

void MergeShards(const std::string& out_dir, const std::vector<std::string>& inputs_in, std::ostream& log) {
  std::vector<std::string> inputs = inputs_in.empty() ? std::vector<std::string>{out_dir} : inputs_in;
  struct Part {
    std::string input;
    std::string file;
    DatasetHeader header;
    ShardSpec shard;
    std::vector<SampleRecord> records;
  };
  std::vector<Part> parts;
  for (const std::string& input : inputs) {
    const fs::path dir = fs::path(input) / "shards";
    HANDFIT_CHECK(fs::is_directory(dir), "merge: '" << input << "' has no shards/ folder (was it written with --shard?)");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".json") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) {
      const Json j = ReadJsonFile(f.string());
      HANDFIT_CHECK(j.value("format", "") == kShardFormat, "merge: '" << f.string() << "' is not a " << kShardFormat << " file");
      Part p;
      p.input = input;
      p.file = f.string();
      p.header = HeaderFromJson(j, f.string());
      p.shard.index = j.at("shard").at("index").get<uint64_t>();
      p.shard.count = j.at("shard").at("count").get<uint64_t>();
      for (const Json& r : j.at("records")) p.records.push_back(RecordFromJson(r));
      parts.push_back(std::move(p));
    }
  }
  HANDFIT_CHECK(!parts.empty(), "merge: no shard files found");
  const Part& ref = parts.front();
  std::map<uint64_t, const Part*> by_shard;
  for (const Part& p : parts) {
    HANDFIT_CHECK(p.header.config_hash == ref.header.config_hash,
                  "merge: " << p.file << " has config " << p.header.config_hash << " but " << ref.file << " has "
                            << ref.header.config_hash);
    HANDFIT_CHECK(p.header.seed == ref.header.seed && p.header.count == ref.header.count,
                  "merge: " << p.file << " (seed " << p.header.seed << ", count " << p.header.count << ") differs from "
                            << ref.file << " (seed " << ref.header.seed << ", count " << ref.header.count << ")");
    HANDFIT_CHECK(p.header.version == ref.header.version,
                  "merge: " << p.file << " was written by version " << p.header.version << ", " << ref.file << " by "
                            << ref.header.version << " (bytes may differ; regenerate with one version)");
    HANDFIT_CHECK(p.shard.count == ref.shard.count,
                  "merge: " << p.file << " is one of " << p.shard.count << " shards, " << ref.file << " one of "
                            << ref.shard.count);
    const auto [it, inserted] = by_shard.emplace(p.shard.index, &p);
    HANDFIT_CHECK(inserted, "merge: shard " << p.shard.index << " appears twice (" << it->second->file << ", " << p.file << ")");
  }
  std::string missing;
  for (uint64_t i = 0; i < ref.shard.count; ++i)
    if (!by_shard.count(i)) missing += (missing.empty() ? "" : ", ") + std::to_string(i);
  HANDFIT_CHECK(missing.empty(), "merge: shards " << missing << " of " << ref.shard.count << " are missing");

  std::vector<SampleRecord> records;
  records.reserve(ref.header.count);
  const fs::path out(out_dir);
  uint64_t copied = 0;
  for (const auto& [index, part] : by_shard) {
    const auto [first, end] = ShardRange(ref.header.count, part->shard);
    HANDFIT_CHECK(part->records.size() == end - first,
                  "merge: " << part->file << " lists " << part->records.size() << " samples, expected " << end - first);
    for (const SampleRecord& r : part->records) {
      const std::string rel = SampleRelDir(r.index, ref.header.count);
      const fs::path target = out / rel;
      const fs::path source = fs::path(part->input) / rel;
      if (!fs::exists(target)) {
        HANDFIT_CHECK(fs::exists(source), "merge: sample folder '" << source.string() << "' is missing");
        fs::create_directories(target.parent_path());
        const fs::path tmp = out / ".tmp" / ("merge-" + SampleDirName(r.index, ref.header.count));
        fs::remove_all(tmp);
        fs::create_directories(tmp.parent_path());
        fs::copy(source, tmp, fs::copy_options::recursive);
        fs::rename(tmp, target);
        ++copied;
      }
      records.push_back(r);
    }
  }
  WriteDatasetIndex(out_dir, ref.header, records);
  log << "merged " << parts.size() << " shards, " << records.size() << " samples (" << copied << " copied) into " << out_dir
      << "\n";
}

}  // namespace handfit::dataset
