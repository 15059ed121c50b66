#include "dataset/dataset_index.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <ostream>

#include "core/check.h"
#include "core/json_io.h"
#include "dataset/json_fields.h"
#include "dataset/sha256.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

constexpr char kManifestFormat[] = "handfit.dataset/1";
constexpr char kShardFormat[] = "handfit.dataset-shard/1";

Json HeaderJson(const DatasetHeader& h) {
  Json j = {{"name", h.name},         {"config", h.config}, {"config_hash", h.config_hash}, {"seed", h.seed},
            {"count", h.count},       {"version", h.version}, {"layout", OutputFormatName(h.layout.format)}};
  if (h.layout.webdataset()) j["samples_per_tar"] = h.layout.samples_per_tar;
  return j;
}

DatasetHeader HeaderFromJson(const Json& j, const std::string& where) {
  DatasetHeader h;
  h.name = StringField(j, "name", where);
  h.config = Field(j, "config", where);
  h.config_hash = StringField(j, "config_hash", where);
  h.seed = UnsignedField(j, "seed", where);
  h.count = UnsignedField(j, "count", where);
  h.version = StringField(j, "version", where);
  h.layout = LayoutFromJson(j, where);
  return h;
}

// A shard index's record: the files of a folders sample (a webdataset sample's files are in its
// tar file's index) and the COCO entries.
Json RecordJson(const SampleRecord& r, const OutputLayout& layout) {
  Json j = {{"index", r.index}, {"coco", {r.coco[0], r.coco[1]}}};
  if (!layout.webdataset()) {
    Json files = Json::array();
    for (const FileEntry& e : r.files) files.push_back({{"name", e.name}, {"sha256", e.sha256}, {"bytes", e.bytes}});
    j["files"] = files;
  }
  return j;
}

SampleRecord RecordFromJson(const Json& j, const std::string& where) {
  SampleRecord r;
  r.index = UnsignedField(j, "index", where);
  if (j.contains("files")) {
    for (const Json& f : ArrayField(j, "files", where)) {
      const std::string file_where = where + " file";
      r.files.push_back({StringField(f, "name", file_where), StringField(f, "sha256", file_where),
                         UnsignedField(f, "bytes", file_where)});
    }
  }
  const Json& coco = ArrayField(j, "coco", where);
  HANDFIT_CHECK(coco.size() == 2, where << ": 'coco' must hold the left and right entries, got " << coco.size());
  r.coco = {coco[0], coco[1]};
  return r;
}

Json TarEntryJson(const TarEntry& t) {
  return {{"path", t.file.name},
          {"sha256", t.file.sha256},
          {"bytes", t.file.bytes},
          {"first", t.first},
          {"end", t.end},
          {"index", ManifestFileJson(t.index.name, t.index)}};
}

TarEntry TarEntryFromJson(const Json& j, const std::string& where) {
  TarEntry t;
  t.file = {StringField(j, "path", where), StringField(j, "sha256", where), UnsignedField(j, "bytes", where), 0};
  t.first = UnsignedField(j, "first", where);
  t.end = UnsignedField(j, "end", where);
  const Json& index = Field(j, "index", where);
  const std::string index_where = where + " index";
  t.index = {StringField(index, "path", index_where), StringField(index, "sha256", index_where),
             UnsignedField(index, "bytes", index_where), 0};
  return t;
}

std::string WriteAndHash(const fs::path& path, const std::string& text, FileEntry* entry) {
  WriteTextFile(path.string(), text);
  entry->sha256 = Sha256Hex(text);
  entry->bytes = text.size();
  return entry->sha256;
}

// Writes annotations/{left,right}.json; returns their manifest entries.
Json WriteAnnotations(const fs::path& root, const DatasetHeader& header, const std::vector<SampleRecord>& records) {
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
  return annotation_files;
}

}  // namespace

DatasetHeader MakeHeader(const DatasetConfig& config, uint64_t count, const std::string& version,
                         const OutputLayout& layout) {
  layout.Check();
  DatasetHeader h;
  h.name = config.name;
  h.config = ConfigToJson(config);
  h.config_hash = ConfigHash(config);
  h.seed = config.seed;
  h.count = count;
  h.version = version;
  h.layout = layout;
  return h;
}

OutputLayout LayoutFromJson(const Json& j, const std::string& where) {
  OutputLayout layout;
  const std::string format = j.contains("layout") ? StringField(j, "layout", where) : std::string("folders");
  HANDFIT_CHECK(format == "folders" || format == "webdataset",
                where << ": 'layout' must be \"folders\" or \"webdataset\", got " << ShownJson(Json(format)));
  layout.format = ParseOutputFormat(format);
  if (layout.webdataset()) layout.samples_per_tar = UnsignedField(j, "samples_per_tar", where);
  layout.Check();
  return layout;
}

SampleRecord MakeSampleRecord(uint64_t index,
                              std::vector<FileEntry> files,
                              const std::string& truth_json,
                              uint64_t count,
                              const OutputLayout& layout) {
  SampleRecord r;
  r.index = index;
  r.files = std::move(files);
  std::sort(r.files.begin(), r.files.end(), [](const FileEntry& a, const FileEntry& b) { return a.name < b.name; });
  const Json truth = ParseJson(truth_json);
  for (int view = 0; view < 2; ++view) r.coco[view] = CocoEntriesFromTruth(truth, view, count, layout);
  return r;
}

SampleRecord ReadSampleRecord(const std::string& dataset_dir, uint64_t index, uint64_t count) {
  const fs::path dir = fs::path(dataset_dir) / SampleRelDir(index, count);
  std::vector<FileEntry> files = ReadSampleChecksums(dir.string());
  const std::string checksums = ReadFileBytes((dir / "checksums.sha256").string());
  files.push_back({"checksums.sha256", Sha256Hex(checksums), checksums.size()});
  const std::string truth_path = (dir / "truth.json").string();
  try {
    return MakeSampleRecord(index, std::move(files), ReadFileBytes(truth_path), count, OutputLayout{});
  } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
    throw std::runtime_error("malformed JSON in '" + truth_path + "': " + e.what());
  }
}

Json ManifestFileJson(const std::string& path, const FileEntry& entry) {
  return {{"path", path}, {"sha256", entry.sha256}, {"bytes", entry.bytes}};
}

void WriteDatasetIndex(const std::string& dataset_dir,
                       const DatasetHeader& header,
                       const std::vector<SampleRecord>& records,
                       const std::vector<TarEntry>& tars) {
  HANDFIT_CHECK(records.size() == header.count,
                "dataset index: expected " << header.count << " samples, got " << records.size());
  for (size_t i = 0; i < records.size(); ++i)
    HANDFIT_CHECK(records[i].index == i, "dataset index: record " << i << " has index " << records[i].index);
  const uint64_t num_tars = header.layout.webdataset() ? TarCount(header.count, header.layout) : 0;
  HANDFIT_CHECK(tars.size() == num_tars, "dataset index: expected " << num_tars << " tar files, got " << tars.size());
  for (size_t t = 0; t < tars.size(); ++t)
    HANDFIT_CHECK(tars[t].tar == t, "dataset index: tar entry " << t << " is tar file " << tars[t].tar);
  const fs::path root(dataset_dir);
  Json manifest = HeaderJson(header);
  manifest["format"] = kManifestFormat;
  manifest["hash_algorithm"] = "sha256 (OpenSSL EVP)";
  manifest["annotations"] = WriteAnnotations(root, header, records);
  if (header.layout.webdataset()) {
    Json entries = Json::array();
    for (const TarEntry& t : tars) entries.push_back(TarEntryJson(t));
    manifest["tars"] = entries;
  } else {
    Json samples = Json::array();
    for (const SampleRecord& r : records) {
      Json files = Json::array();
      const std::string dir = SampleRelDir(r.index, header.count);
      for (const FileEntry& e : r.files) files.push_back(ManifestFileJson(dir + "/" + e.name, e));
      samples.push_back({{"index", r.index}, {"files", files}});
    }
    manifest["samples"] = samples;
  }
  WriteTextFile((root / "manifest.json").string(), manifest.dump(1) + "\n");
}

void WriteShardIndex(const std::string& dataset_dir,
                     const DatasetHeader& header,
                     const ShardSpec& shard,
                     const std::vector<SampleRecord>& records,
                     const std::vector<TarEntry>& tars) {
  const auto [first, end] = ShardSampleRange(header.count, shard, header.layout);
  HANDFIT_CHECK(records.size() == end - first, "shard index: expected " << end - first << " samples, got " << records.size());
  Json j = HeaderJson(header);
  j["format"] = kShardFormat;
  j["shard"] = {{"index", shard.index}, {"count", shard.count}, {"first", first}, {"end", end}};
  Json recs = Json::array();
  for (const SampleRecord& r : records) recs.push_back(RecordJson(r, header.layout));
  j["records"] = recs;
  if (header.layout.webdataset()) {
    Json entries = Json::array();
    for (const TarEntry& t : tars) entries.push_back(TarEntryJson(t));
    j["tars"] = entries;
  }
  const fs::path dir = fs::path(dataset_dir) / "shards";
  fs::create_directories(dir);
  WriteTextFile((dir / (ShardName(shard) + ".json")).string(), j.dump() + "\n");
}

namespace {

// One shard index read by MergeShards.
struct ShardPart {
  std::string input;  // the dataset folder it came from
  std::string file;
  DatasetHeader header;
  ShardSpec shard;
  std::vector<SampleRecord> records;
  std::vector<TarEntry> tars;
};

// Throws std::invalid_argument naming the file and the key of a malformed field.
ShardPart ShardPartFromJson(const Json& j, const std::string& input, const std::string& file) {
  const std::string where = "merge: shard index '" + file + "'";
  HANDFIT_CHECK(j.is_object() && j.contains("format") && j["format"] == kShardFormat,
                where << " is not a " << kShardFormat << " file");
  ShardPart p;
  p.input = input;
  p.file = file;
  p.header = HeaderFromJson(j, where);
  const Json& shard = Field(j, "shard", where);
  p.shard.index = UnsignedField(shard, "index", where + " shard");
  p.shard.count = UnsignedField(shard, "count", where + " shard");
  const Json& records = ArrayField(j, "records", where);
  for (size_t i = 0; i < records.size(); ++i) {
    p.records.push_back(RecordFromJson(records[i], where + " record " + std::to_string(i)));
  }
  if (j.contains("tars")) {
    const Json& tars = ArrayField(j, "tars", where);
    for (size_t i = 0; i < tars.size(); ++i)
      p.tars.push_back(TarEntryFromJson(tars[i], where + " tar " + std::to_string(i)));
  }
  return p;
}

std::vector<ShardPart> ReadShardParts(const std::vector<std::string>& inputs) {
  std::vector<ShardPart> parts;
  for (const std::string& input : inputs) {
    const fs::path dir = fs::path(input) / "shards";
    HANDFIT_CHECK(fs::is_directory(dir),
                  "merge: " << Quoted(input) << " has no shards/ folder (was it written with --shard?)");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().extension() == ".json") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) parts.push_back(ShardPartFromJson(ReadJsonFile(f.string()), input, f.string()));
  }
  HANDFIT_CHECK(!parts.empty(), "merge: no shard files found");
  return parts;
}

// The parts by shard index, after checking that they are the K shards of one dataset.
std::map<uint64_t, const ShardPart*> CheckShardParts(const std::vector<ShardPart>& parts) {
  const ShardPart& ref = parts.front();
  std::map<uint64_t, const ShardPart*> by_shard;
  for (const ShardPart& p : parts) {
    HANDFIT_CHECK(p.header.config_hash == ref.header.config_hash,
                  "merge: " << p.file << " has config " << p.header.config_hash << " but " << ref.file << " has "
                            << ref.header.config_hash);
    HANDFIT_CHECK(p.header.seed == ref.header.seed && p.header.count == ref.header.count,
                  "merge: " << p.file << " (seed " << p.header.seed << ", count " << p.header.count << ") differs from "
                            << ref.file << " (seed " << ref.header.seed << ", count " << ref.header.count << ")");
    HANDFIT_CHECK(p.header.version == ref.header.version,
                  "merge: " << p.file << " was written by version " << p.header.version << ", " << ref.file << " by "
                            << ref.header.version << " (bytes may differ; regenerate with one version)");
    HANDFIT_CHECK(p.header.layout.format == ref.header.layout.format &&
                      p.header.layout.samples_per_tar == ref.header.layout.samples_per_tar,
                  "merge: " << p.file << " has layout " << OutputFormatName(p.header.layout.format) << " ("
                            << p.header.layout.samples_per_tar << " samples per tar), " << ref.file << " "
                            << OutputFormatName(ref.header.layout.format) << " (" << ref.header.layout.samples_per_tar
                            << ")");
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
  return by_shard;
}

// Copies `rel` (a file or folder) from `input` into `out` when `out` lacks it, through a
// temporary name so that `out` never holds a partial copy. Returns whether it copied.
bool CopyIfMissing(const fs::path& input, const fs::path& out, const std::string& rel) {
  // Paths come from shard files: only what lies inside the dataset folder is copied.
  const fs::path normal = fs::path(rel).lexically_normal();
  HANDFIT_CHECK(!rel.empty() && normal.is_relative() && *normal.begin() != "..",
                "merge: path " << ShownJson(Json(rel)) << " in a shard index leaves the dataset folder");
  const fs::path target = out / rel;
  if (fs::exists(target)) return false;
  const fs::path source = input / rel;
  HANDFIT_CHECK(fs::exists(source), "merge: '" << source.string() << "' is missing");
  fs::create_directories(target.parent_path());
  const fs::path tmp = out / ".tmp" / ("merge-" + fs::path(rel).filename().string());
  fs::remove_all(tmp);
  fs::create_directories(tmp.parent_path());
  fs::copy(source, tmp, fs::copy_options::recursive);
  fs::rename(tmp, target);
  return true;
}

}  // namespace

void MergeShards(const std::string& out_dir, const std::vector<std::string>& inputs_in, std::ostream& log) {
  const std::vector<std::string> inputs = inputs_in.empty() ? std::vector<std::string>{out_dir} : inputs_in;
  const std::vector<ShardPart> parts = ReadShardParts(inputs);
  const std::map<uint64_t, const ShardPart*> by_shard = CheckShardParts(parts);
  const DatasetHeader& header = parts.front().header;
  std::vector<SampleRecord> records;
  records.reserve(header.count);
  std::vector<TarEntry> tars;
  const fs::path out(out_dir);
  uint64_t copied = 0;
  for (const auto& [index, part] : by_shard) {
    const auto [first, end] = ShardSampleRange(header.count, part->shard, header.layout);
    HANDFIT_CHECK(part->records.size() == end - first,
                  "merge: " << part->file << " lists " << part->records.size() << " samples, expected " << end - first);
    if (header.layout.webdataset()) {
      for (const TarEntry& t : part->tars) {
        copied += CopyIfMissing(part->input, out, t.index.name);
        copied += CopyIfMissing(part->input, out, t.file.name);
        tars.push_back(t);
      }
    } else {
      for (const SampleRecord& r : part->records) copied += CopyIfMissing(part->input, out, SampleRelDir(r.index, header.count));
    }
    records.insert(records.end(), part->records.begin(), part->records.end());
  }
  for (size_t t = 0; t < tars.size(); ++t) tars[t].tar = t;
  WriteDatasetIndex(out_dir, header, records, tars);
  log << "merged " << parts.size() << " shards, " << records.size() << " samples (" << copied << " files or folders copied) into "
      << out_dir << "\n";
}

}  // namespace handfit::dataset
