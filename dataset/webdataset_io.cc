#include "dataset/webdataset_io.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <map>
#include <stdexcept>

#include "core/check.h"
#include "core/json_io.h"
#include "dataset/tar_io.h"

namespace handfit::dataset {
namespace fs = std::filesystem;
namespace {

constexpr char kTarIndexFormat[] = "handfit.webdataset-index/1";

std::string ReadTruthMember(const std::string& tar_path, const std::vector<FileEntry>& files) {
  for (const FileEntry& f : files)
    if (f.name == "truth.json") return ReadFileRange(tar_path, f.offset, f.bytes);
  throw std::runtime_error("'" + tar_path + "': a sample has no truth.json member");
}

Json TarIndexJson(const TarEntry& entry, uint64_t count, const std::vector<SampleRecord>& records) {
  Json samples = Json::array();
  for (const SampleRecord& r : records) {
    Json members = Json::array();
    for (const FileEntry& f : r.files) {
      members.push_back({{"name", TarMemberName(r.index, count, f.name)},
                         {"offset", f.offset},
                         {"bytes", f.bytes},
                         {"sha256", f.sha256}});
    }
    samples.push_back({{"index", r.index}, {"key", SampleDirName(r.index, count)}, {"members", members}});
  }
  return {{"format", kTarIndexFormat},
          {"tar", entry.file.name},
          {"bytes", entry.file.bytes},
          {"sha256", entry.file.sha256},
          {"first", entry.first},
          {"end", entry.end},
          {"samples", samples}};
}

// Records of the complete samples at the start of a partial tar file; truncates what follows.
uint64_t RecoverPartial(const std::string& path, uint64_t first, uint64_t end, uint64_t count, const OutputLayout& layout,
                        std::vector<SampleRecord>* resumed) {
  const TarListing listing = ListTarFile(path);
  const std::vector<std::string>& names = SampleFileNames();
  uint64_t keep_bytes = 0;
  uint64_t index = first;
  for (size_t at = 0; index < end && at + names.size() <= listing.members.size(); at += names.size(), ++index) {
    std::vector<FileEntry> files;
    for (size_t k = 0; k < names.size(); ++k) {
      const TarMember& m = listing.members[at + k];
      if (m.name != TarMemberName(index, count, names[k])) {
        throw std::runtime_error("'" + path + "': member '" + m.name + "' where '" + TarMemberName(index, count, names[k]) +
                                 "' was expected (not written by this run?)");
      }
      files.push_back({names[k], Sha256Hex(ReadFileRange(path, m.data_offset, m.size)), m.size, m.data_offset});
    }
    const TarMember& last = listing.members[at + names.size() - 1];
    keep_bytes = last.data_offset + (last.size + kTarBlockBytes - 1) / kTarBlockBytes * kTarBlockBytes;
    const std::string truth = ReadTruthMember(path, files);
    resumed->push_back(MakeSampleRecord(index, std::move(files), truth, count, layout));
  }
  fs::resize_file(path, keep_bytes);
  return index;
}

}  // namespace

std::string TarPartialPath(const std::string& dataset_dir, uint64_t tar, uint64_t count, const OutputLayout& layout) {
  const std::string name = fs::path(TarRelPath(tar, count, layout)).filename().string();
  return (fs::path(dataset_dir) / ".tmp" / ("webdataset-" + name + ".partial")).string();
}

TarFileWriter::TarFileWriter(const std::string& dataset_dir,
                             uint64_t tar,
                             uint64_t count,
                             const OutputLayout& layout,
                             bool resume,
                             std::vector<SampleRecord>* resumed)
    : dataset_dir_(dataset_dir), tar_(tar), count_(count), layout_(layout) {
  std::tie(first_, end_) = TarSampleRange(tar, count, layout);
  next_ = first_;
  partial_path_ = TarPartialPath(dataset_dir, tar, count, layout);
  fs::create_directories(fs::path(partial_path_).parent_path());
  if (fs::exists(partial_path_)) {
    HANDFIT_CHECK(resume, "dataset: '" << partial_path_ << "' is a partly written tar file; pass --resume to continue it");
    next_ = RecoverPartial(partial_path_, first_, end_, count, layout, resumed);
    bytes_ = fs::file_size(partial_path_);
    std::ifstream in(partial_path_, std::ios::binary);
    std::vector<char> buffer(1 << 20);
    for (uint64_t left = bytes_; left > 0;) {
      const size_t n = static_cast<size_t>(std::min<uint64_t>(left, buffer.size()));
      if (!in.read(buffer.data(), static_cast<std::streamsize>(n))) throw std::runtime_error("cannot read '" + partial_path_ + "'");
      hash_.Update(buffer.data(), n);
      left -= n;
    }
  }
  out_.open(partial_path_, std::ios::binary | std::ios::app);
  if (!out_) throw std::runtime_error("cannot write '" + partial_path_ + "'");
}

SampleRecord TarFileWriter::Append(uint64_t index, const std::vector<EncodedFile>& files, double* hash_s) {
  HANDFIT_CHECK(index == next_ && index < end_, "tar writer: sample " << index << " appended where " << next_ << " was expected");
  std::vector<const EncodedFile*> sorted;
  for (const EncodedFile& f : files) sorted.push_back(&f);
  std::sort(sorted.begin(), sorted.end(), [](const EncodedFile* a, const EncodedFile* b) { return a->name < b->name; });
  std::string block;
  std::vector<FileEntry> entries;
  const std::string* truth = nullptr;
  const auto hash_start = std::chrono::steady_clock::now();
  for (const EncodedFile* f : sorted) entries.push_back({f->name, Sha256Hex(f->bytes), f->bytes.size(), 0});
  double hashing = std::chrono::duration<double>(std::chrono::steady_clock::now() - hash_start).count();
  for (size_t k = 0; k < sorted.size(); ++k) {
    entries[k].offset = bytes_ + AppendTarMember(TarMemberName(index, count_, sorted[k]->name), sorted[k]->bytes, &block);
    if (sorted[k]->name == "truth.json") truth = &sorted[k]->bytes;
  }
  HANDFIT_CHECK(truth != nullptr, "tar writer: sample " << index << " has no truth.json");
  out_.write(block.data(), static_cast<std::streamsize>(block.size()));
  out_.flush();
  if (!out_) throw std::runtime_error("write failed for '" + partial_path_ + "'");
  const auto tar_hash_start = std::chrono::steady_clock::now();
  hash_.Update(block.data(), block.size());
  hashing += std::chrono::duration<double>(std::chrono::steady_clock::now() - tar_hash_start).count();
  bytes_ += block.size();
  ++next_;
  if (hash_s) *hash_s += hashing;
  return MakeSampleRecord(index, std::move(entries), *truth, count_, layout_);
}

TarEntry TarFileWriter::Finish(const std::vector<SampleRecord>& records) {
  HANDFIT_CHECK(next_ == end_, "tar writer: finished at sample " << next_ << " of [" << first_ << ", " << end_ << ")");
  std::string end_marker;
  AppendTarEnd(&end_marker);
  out_.write(end_marker.data(), static_cast<std::streamsize>(end_marker.size()));
  out_.close();
  if (!out_) throw std::runtime_error("write failed for '" + partial_path_ + "'");
  hash_.Update(end_marker.data(), end_marker.size());
  bytes_ += end_marker.size();
  TarEntry entry;
  entry.tar = tar_;
  entry.first = first_;
  entry.end = end_;
  entry.file = {TarRelPath(tar_, count_, layout_), hash_.FinalHex(), bytes_, 0};
  // The index first, then the tar file: a tar file in webdataset/ always has its index.
  const fs::path root(dataset_dir_);
  fs::create_directories(root / "webdataset");
  const std::string index_text = TarIndexJson(entry, count_, records).dump(1) + "\n";
  const std::string index_rel = TarIndexRelPath(tar_, count_, layout_);
  const fs::path index_tmp = fs::path(partial_path_ + ".index");
  WriteTextFile(index_tmp.string(), index_text);
  fs::rename(index_tmp, root / index_rel);
  fs::rename(partial_path_, root / entry.file.name);
  entry.index = {index_rel, Sha256Hex(index_text), index_text.size(), 0};
  return entry;
}

bool TarFileComplete(const std::string& dataset_dir, uint64_t tar, uint64_t count, const OutputLayout& layout) {
  const fs::path root(dataset_dir);
  return fs::is_regular_file(root / TarRelPath(tar, count, layout)) &&
         fs::is_regular_file(root / TarIndexRelPath(tar, count, layout));
}

TarIndex ParseTarIndex(const Json& j, const std::string& context) {
  TarIndex index;
  try {
    HANDFIT_CHECK(j.value("format", "") == kTarIndexFormat, "not a " << kTarIndexFormat << " file");
    index.tar_path = j.at("tar").get<std::string>();
    index.tar_bytes = j.at("bytes").get<uint64_t>();
    index.tar_sha256 = j.at("sha256").get<std::string>();
    index.first = j.at("first").get<uint64_t>();
    index.end = j.at("end").get<uint64_t>();
    for (const Json& s : j.at("samples")) {
      TarIndex::Sample sample;
      sample.index = s.at("index").get<uint64_t>();
      sample.key = s.at("key").get<std::string>();
      for (const Json& m : s.at("members")) {
        sample.members.push_back({m.at("name").get<std::string>(), m.at("sha256").get<std::string>(),
                                  m.at("bytes").get<uint64_t>(), m.at("offset").get<uint64_t>()});
        // A member is the sample's key, a dot and a file name (the WebDataset convention).
        const std::string& name = sample.members.back().name;
        HANDFIT_CHECK(name.size() > sample.key.size() + 1 && name.compare(0, sample.key.size(), sample.key) == 0 &&
                          name[sample.key.size()] == '.',
                      "member " << ShownJson(Json(name)) << " does not start with its sample's key "
                                << ShownJson(Json(sample.key)) << " and a dot");
      }
      index.samples.push_back(std::move(sample));
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(context + ": malformed tar index: " + e.what());
  }
  return index;
}

TarEntry ReadCompleteTar(const std::string& dataset_dir,
                         uint64_t tar,
                         uint64_t count,
                         const OutputLayout& layout,
                         std::vector<SampleRecord>* records) {
  const fs::path root(dataset_dir);
  const std::string index_rel = TarIndexRelPath(tar, count, layout);
  const std::string index_text = ReadFileBytes((root / index_rel).string());
  Json index_json;
  try {
    index_json = ParseJson(index_text);
  } catch (const JsonSyntaxError& e) {
    throw std::runtime_error("malformed JSON in '" + index_rel + "': " + e.what());
  }
  const TarIndex index = ParseTarIndex(index_json, index_rel);
  TarEntry entry;
  entry.tar = tar;
  std::tie(entry.first, entry.end) = TarSampleRange(tar, count, layout);
  HANDFIT_CHECK(index.tar_path == TarRelPath(tar, count, layout) && index.first == entry.first && index.end == entry.end &&
                    index.samples.size() == entry.end - entry.first,
                index_rel << " describes " << index.tar_path << " [" << index.first << ", " << index.end << ") with "
                          << index.samples.size() << " samples, expected " << TarRelPath(tar, count, layout) << " ["
                          << entry.first << ", " << entry.end << ")");
  entry.file = {index.tar_path, index.tar_sha256, index.tar_bytes, 0};
  entry.index = {index_rel, Sha256Hex(index_text), index_text.size(), 0};
  const std::string tar_path = (root / index.tar_path).string();
  for (const TarIndex::Sample& s : index.samples) {
    std::vector<FileEntry> files;
    const std::string prefix = s.key + ".";
    for (const FileEntry& m : s.members) {
      HANDFIT_CHECK(m.name.rfind(prefix, 0) == 0, index_rel << ": member " << m.name << " is not of sample " << s.key);
      files.push_back({m.name.substr(prefix.size()), m.sha256, m.bytes, m.offset});
    }
    const std::string truth = ReadTruthMember(tar_path, files);
    records->push_back(MakeSampleRecord(s.index, std::move(files), truth, count, layout));
  }
  return entry;
}

}  // namespace handfit::dataset
