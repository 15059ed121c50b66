#include "dataset/verify.h"

#include <algorithm>
#include <atomic>
#include <exception>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "core/check.h"
#include "core/json_io.h"
#include "dataset/dataset_index.h"
#include "dataset/json_fields.h"
#include "dataset/sample_io.h"
#include "dataset/sha256.h"
#include "dataset/tar_io.h"
#include "dataset/verify_sample.h"
#include "dataset/webdataset_io.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

// What every sample check needs from the dataset-level files.
struct DatasetContext {
  fs::path root;
  uint64_t count = 0;
  OutputLayout layout;
  std::array<Json, 2> coco;                              // the annotation files, or null
  std::array<std::map<uint64_t, Json>, 2> coco_by_index;  // {"image", "annotation"} per sample index
};

// Runs fn(i) for i in [0, n) on `jobs` threads. The first exception an item throws is rethrown
// after every thread has joined (escaping a thread it would end the process).
void ParallelFor(size_t n, int jobs, const std::function<void(size_t)>& fn) {
  std::atomic<size_t> next{0};
  std::mutex mutex;
  std::exception_ptr first_error;
  std::vector<std::thread> threads;
  for (int j = 0; j < jobs; ++j) {
    threads.emplace_back([&] {
      for (size_t i = next++; i < n; i = next++) {
        try {
          fn(i);
        } catch (...) {
          const std::lock_guard<std::mutex> lock(mutex);
          if (!first_error) first_error = std::current_exception();
        }
      }
    });
  }
  for (std::thread& t : threads) t.join();
  if (first_error) std::rethrow_exception(first_error);
}

// Reads the annotation files the manifest lists (checksums) and indexes their entries.
void ReadAnnotations(const Json& manifest, DatasetContext* ctx, VerifyReport* report, VerifyCollector* out) {
  try {
    for (const Json& a : ArrayField(manifest, "annotations", "manifest")) {
      const std::string path = StringField(a, "path", "annotation entry");
      if (path != "annotations/left.json" && path != "annotations/right.json") {
        out->Add("", "manifest.json",
                 StrCat("annotation path ", ShownJson(Json(path)),
                        " is not annotations/left.json or annotations/right.json (not read)"));
        continue;
      }
      std::string bytes;
      try {
        bytes = ReadFileBytes((ctx->root / path).string());
      } catch (const std::exception&) {
        out->Add("", path, "missing");
        continue;
      }
      ++report->files_checked;
      if (Sha256Hex(bytes) != StringField(a, "sha256", path)) out->Add("", path, "SHA-256 does not match the manifest");
      try {
        const Json j = ParseJson(bytes);
        for (int view = 0; view < 2; ++view)
          if (path == std::string("annotations/") + kViewNames[view] + ".json") ctx->coco[view] = j;
      } catch (const JsonSyntaxError& e) {
        out->Add("", path, std::string("does not parse: ") + e.what());
      }
    }
  } catch (const std::exception& e) {
    out->Add("", "manifest.json", std::string("malformed annotations list: ") + e.what());
  }
  for (int view = 0; view < 2; ++view) {
    if (ctx->coco[view].is_null()) continue;
    try {
      for (const Json& img : ctx->coco[view].at("images"))
        ctx->coco_by_index[view][img.at("id").get<uint64_t>() - 1]["image"] = img;
      for (const Json& ann : ctx->coco[view].at("annotations"))
        ctx->coco_by_index[view][ann.at("image_id").get<uint64_t>() - 1]["annotation"] = ann;
    } catch (const std::exception& e) {
      out->Add("", std::string("annotations/") + kViewNames[view] + ".json", std::string("malformed: ") + e.what());
    }
  }
}

// The sample's COCO entries per view (null, with a problem, when an annotation file lacks them).
std::array<const Json*, 2> FindCoco(const DatasetContext& ctx, uint64_t index, const std::string& sample,
                                    VerifyCollector* out) {
  std::array<const Json*, 2> found{};
  for (int view = 0; view < 2; ++view) {
    if (ctx.coco[view].is_null()) continue;
    auto it = ctx.coco_by_index[view].find(index);
    if (it == ctx.coco_by_index[view].end() || !it->second.contains("image") || !it->second.contains("annotation")) {
      out->Add(sample, std::string("annotations/") + kViewNames[view] + ".json", "no image/annotation for this sample");
    } else {
      found[view] = &it->second;
    }
  }
  return found;
}

// A sample folder holds SampleFileNames() and the checksums of them.
bool IsSampleFileName(const std::string& name) {
  const std::vector<std::string>& names = SampleFileNames();
  return name == "checksums.sha256" || std::find(names.begin(), names.end(), name) != names.end();
}

// Files in a sample folder that no sample has.
void ReportExtraFiles(const fs::path& root, const std::string& rel_dir, const std::string& sample,
                      VerifyCollector* out) {
  std::error_code error;
  for (fs::directory_iterator it(root / rel_dir, error), end; !error && it != end; it.increment(error)) {
    const std::string name = it->path().filename().string();
    if (!IsSampleFileName(name)) out->Add(sample, rel_dir + "/" + name, "extra file: not part of a sample");
  }
}

// Size and SHA-256 of `bytes` against a manifest or index entry.
void CheckBytes(const std::string& sample, const std::string& path, const std::string& bytes, const Json& entry,
                const char* listed_in, VerifyCollector* out) {
  const uint64_t listed_bytes = UnsignedField(entry, "bytes", path);
  if (bytes.size() != listed_bytes)
    out->Add(sample, path, StrCat("size ", bytes.size(), " bytes, ", listed_in, " says ", listed_bytes));
  if (Sha256Hex(bytes) != StringField(entry, "sha256", path))
    out->Add(sample, path, StrCat("SHA-256 does not match the ", listed_in));
}

// Folders layout: every sample folder the manifest lists, and none that it does not.
uint64_t VerifyFolders(const Json& manifest, const DatasetContext& ctx, int jobs, VerifyCollector* out) {
  const Json& samples = ArrayField(manifest, "samples", "manifest");
  if (samples.size() != ctx.count)
    out->Add("", "manifest.json", StrCat("lists ", samples.size(), " samples but count is ", ctx.count));
  std::atomic<uint64_t> files_checked{0};
  ParallelFor(samples.size(), jobs, [&](size_t s) {
    const Json& entry = samples[s];
    SampleToCheck check;
    uint64_t index = s;
    try {
      const std::string where = StrCat("sample entry ", s);
      HANDFIT_CHECK(entry.is_object(), where << " must be an object, got " << ShownJson(entry));
      if (entry.contains("index")) index = UnsignedField(entry, "index", where);
    } catch (const std::exception& e) {
      out->Add(SampleDirName(s, ctx.count), "manifest.json", e.what());
      return;
    }
    check.sample = SampleDirName(index, ctx.count);
    const std::string rel_dir = SampleRelDir(index, ctx.count);
    check.file_prefix = rel_dir + "/";
    std::set<std::string> listed_names;
    try {
      for (const Json& f : ArrayField(entry, "files", "sample entry " + check.sample)) {
        const std::string path = StringField(f, "path", "file entry of sample " + check.sample);
        // Only the sample's own files are read: a path elsewhere ("../../etc/passwd") is a problem.
        const std::string name = path.substr(0, check.file_prefix.size()) == check.file_prefix
                                     ? path.substr(check.file_prefix.size())
                                     : std::string();
        if (!IsSampleFileName(name)) {
          out->Add(check.sample, "manifest.json",
                   StrCat("file path ", ShownJson(Json(path)), " is not one of the files of ", rel_dir, " (not read)"));
          continue;
        }
        listed_names.insert(name);
        std::string bytes;
        try {
          bytes = ReadFileBytes((ctx.root / path).string());
        } catch (const std::exception&) {
          out->Add(check.sample, path, "missing");
          continue;
        }
        ++files_checked;
        CheckBytes(check.sample, path, bytes, f, "manifest", out);
        check.files.emplace(name, std::move(bytes));
      }
    } catch (const std::exception& e) {
      out->Add(check.sample, "manifest.json", std::string("malformed sample entry: ") + e.what());
      return;
    }
    for (const std::string& name : SampleFileNames()) {
      if (listed_names.count(name)) continue;  // reported above when missing
      out->Add(check.sample, rel_dir + "/" + name,
               fs::exists(ctx.root / rel_dir / name) ? "not listed in the manifest" : "missing");
    }
    ReportExtraFiles(ctx.root, rel_dir, check.sample, out);
    check.calib_path = (ctx.root / rel_dir / "calib.yml").string();
    check.coco = FindCoco(ctx, index, check.sample, out);
    check.count = ctx.count;
    check.layout = ctx.layout;
    CheckSampleContents(check, out);
  });
  std::set<std::string> listed;
  for (uint64_t i = 0; i < samples.size(); ++i) {
    const Json* index = samples[i].is_object() && samples[i].contains("index") ? &samples[i]["index"] : nullptr;
    // An index of the wrong type was reported above; its folder is counted as listed.
    listed.insert(SampleDirName(index && index->is_number_unsigned() ? index->get<uint64_t>() : i, ctx.count));
  }
  if (fs::is_directory(ctx.root / "samples")) {
    for (const auto& e : fs::directory_iterator(ctx.root / "samples")) {
      const std::string name = e.path().filename().string();
      if (!listed.count(name)) out->Add(name, "samples/" + name, "sample folder not listed in the manifest");
    }
  }
  return files_checked;
}

// One tar file: its index (checksum, agreement with the tar's own headers) and its bytes.
// Returns the parsed index, or nothing when it cannot be read.
std::optional<TarIndex> VerifyTarFile(const Json& entry, const DatasetContext& ctx, uint64_t tar, VerifyCollector* out) {
  const std::string tar_rel = TarRelPath(tar, ctx.count, ctx.layout);
  const std::string index_rel = TarIndexRelPath(tar, ctx.count, ctx.layout);
  const std::string where = StrCat("tar entry ", tar);
  if (StringField(entry, "path", where) != tar_rel)
    out->Add("", "manifest.json",
             StrCat("tar file ", tar, " is listed as ", ShownJson(entry.at("path")), ", expected ", tar_rel));
  std::string index_text;
  try {
    index_text = ReadFileBytes((ctx.root / index_rel).string());
  } catch (const std::exception&) {
    out->Add("", index_rel, "missing");
    return std::nullopt;
  }
  CheckBytes("", index_rel, index_text, Field(entry, "index", where), "manifest", out);
  std::optional<TarIndex> index;
  try {
    index = ParseTarIndex(ParseJson(index_text), index_rel);
  } catch (const std::exception& e) {
    out->Add("", index_rel, e.what());
    return std::nullopt;
  }
  if (index->tar_path != tar_rel) {
    out->Add("", index_rel,
             StrCat("names its tar file ", ShownJson(Json(index->tar_path)), ", expected ", tar_rel, " (not read)"));
    return std::nullopt;
  }
  const std::string tar_path = (ctx.root / tar_rel).string();
  if (!fs::is_regular_file(tar_path)) {
    out->Add("", tar_rel, "missing");
    return std::nullopt;
  }
  if (fs::file_size(tar_path) != UnsignedField(entry, "bytes", where) ||
      Sha256FileHex(tar_path) != StringField(entry, "sha256", where))
    out->Add("", tar_rel, "size or SHA-256 does not match the manifest");
  try {
    const TarListing listing = ListTarFile(tar_path);
    size_t m = 0;
    bool agrees = listing.ended;
    for (const TarIndex::Sample& s : index->samples) {
      for (const FileEntry& member : s.members) {
        agrees = agrees && m < listing.members.size() && listing.members[m].name == member.name &&
                 listing.members[m].data_offset == member.offset && listing.members[m].size == member.bytes;
        ++m;
      }
    }
    if (!agrees || m != listing.members.size()) out->Add("", tar_rel, "its members differ from " + index_rel);
  } catch (const std::exception& e) {
    out->Add("", tar_rel, e.what());
  }
  return index;
}

// Webdataset layout: every tar file the manifest lists, each sample's members, and no
// unlisted tar file.
uint64_t VerifyWebDataset(const Json& manifest, const DatasetContext& ctx, int jobs, VerifyCollector* out) {
  const Json& tars = ArrayField(manifest, "tars", "manifest");
  const uint64_t num_tars = TarCount(ctx.count, ctx.layout);
  if (tars.size() != num_tars) out->Add("", "manifest.json", StrCat("lists ", tars.size(), " tar files, expected ", num_tars));
  std::vector<std::optional<TarIndex>> indexes(tars.size());
  ParallelFor(tars.size(), jobs, [&](size_t t) { indexes[t] = VerifyTarFile(tars[t], ctx, t, out); });
  struct Item {
    const TarIndex* tar;
    const TarIndex::Sample* sample;
  };
  std::vector<Item> items;
  for (const std::optional<TarIndex>& index : indexes)
    if (index)
      for (const TarIndex::Sample& s : index->samples) items.push_back({&*index, &s});
  std::atomic<uint64_t> files_checked{2 * indexes.size()};
  ParallelFor(items.size(), jobs, [&](size_t i) {
    const TarIndex::Sample& s = *items[i].sample;
    const std::string tar_path = (ctx.root / items[i].tar->tar_path).string();
    SampleToCheck check;
    check.sample = SampleDirName(s.index, ctx.count);
    check.file_prefix = items[i].tar->tar_path + ":" + s.key + ".";
    for (const FileEntry& m : s.members) {
      const std::string file = m.name.substr(s.key.size() + 1);
      try {
        std::string bytes = ReadFileRange(tar_path, m.offset, m.bytes);
        ++files_checked;
        if (Sha256Hex(bytes) != m.sha256) out->Add(check.sample, items[i].tar->tar_path + ":" + m.name, "SHA-256 does not match the index");
        check.files.emplace(file, std::move(bytes));
      } catch (const std::exception& e) {
        out->Add(check.sample, items[i].tar->tar_path + ":" + m.name, e.what());
      }
    }
    for (const std::string& name : SampleFileNames())
      if (!check.files.count(name)) out->Add(check.sample, check.file_prefix + name, "missing");
    const fs::path scratch = fs::temp_directory_path() / StrCat("handfit-verify-", ::getpid(), "-", i, ".yml");
    if (check.files.count("calib.yml")) WriteTextFile(scratch.string(), check.files.at("calib.yml"));
    check.calib_path = scratch.string();
    check.coco = FindCoco(ctx, s.index, check.sample, out);
    check.count = ctx.count;
    check.layout = ctx.layout;
    CheckSampleContents(check, out);
    std::error_code ec;
    fs::remove(scratch, ec);
  });
  std::set<uint64_t> seen;
  for (const Item& item : items) seen.insert(item.sample->index);
  if (seen.size() != ctx.count || (!seen.empty() && *seen.rbegin() != ctx.count - 1))
    out->Add("", "manifest.json", StrCat("the tar indexes list ", seen.size(), " distinct samples, count is ", ctx.count));
  std::set<std::string> listed;
  for (uint64_t t = 0; t < num_tars; ++t) {
    listed.insert(fs::path(TarRelPath(t, ctx.count, ctx.layout)).filename().string());
    listed.insert(fs::path(TarIndexRelPath(t, ctx.count, ctx.layout)).filename().string());
  }
  if (fs::is_directory(ctx.root / "webdataset")) {
    for (const auto& e : fs::directory_iterator(ctx.root / "webdataset")) {
      const std::string name = e.path().filename().string();
      if (!listed.count(name)) out->Add("", "webdataset/" + name, "file not listed in the manifest");
    }
  }
  return files_checked;
}

}  // namespace

VerifyReport VerifyDataset(const std::string& dataset_dir, int jobs) {
  HANDFIT_CHECK(jobs >= 1, "verify: --jobs must be at least 1, got " << jobs);
  VerifyReport report;
  VerifyCollector out;
  DatasetContext ctx;
  ctx.root = fs::path(dataset_dir);
  Json manifest;
  try {
    manifest = ReadJsonFile((ctx.root / "manifest.json").string());
    HANDFIT_CHECK(manifest.is_object() && manifest.value("format", Json()) == "handfit.dataset/1",
                  "not a handfit.dataset/1 manifest");
    for (const char* key : {"count", "config", "config_hash"})
      HANDFIT_CHECK(manifest.contains(key), "missing key " << Quoted(key));
    HANDFIT_CHECK(manifest["count"].is_number_unsigned(),
                  "'count' must be a non-negative integer, got " << ShownJson(manifest["count"]));
    HANDFIT_CHECK(manifest["config_hash"].is_string(),
                  "'config_hash' must be a string, got " << ShownJson(manifest["config_hash"]));
    ctx.count = manifest.at("count").get<uint64_t>();
    ctx.layout = LayoutFromJson(manifest, "manifest");
    const std::string hash = "sha256:" + Sha256Hex(manifest.at("config").dump());
    if (hash != manifest.at("config_hash").get<std::string>())
      out.Add("", "manifest.json", "config_hash " + manifest.at("config_hash").get<std::string>() +
                                       " does not match its config (" + hash + ")");
  } catch (const std::exception& e) {
    report.problems.push_back({"", "manifest.json", e.what()});
    return report;
  }
  ReadAnnotations(manifest, &ctx, &report, &out);
  try {
    report.files_checked += ctx.layout.webdataset() ? VerifyWebDataset(manifest, ctx, jobs, &out)
                                                    : VerifyFolders(manifest, ctx, jobs, &out);
  } catch (const std::exception& e) {
    out.Add("", "manifest.json", std::string("malformed: ") + e.what());
  }
  report.samples_checked = ctx.count;
  report.problems = std::move(out.problems);
  report.max_reprojection_error_px = out.max_error_px;
  std::sort(report.problems.begin(), report.problems.end(), [](const VerifyProblem& a, const VerifyProblem& b) {
    return std::tie(a.sample, a.file, a.message) < std::tie(b.sample, b.file, b.message);
  });
  return report;
}

}  // namespace handfit::dataset
