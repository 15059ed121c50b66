#include "dataset/tar_io.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "core/check.h"

namespace handfit::dataset {
namespace {

// ustar header fields: offset and length.
constexpr size_t kNameAt = 0, kModeAt = 100, kUidAt = 108, kGidAt = 116, kSizeAt = 124, kSizeLen = 12,
                 kMtimeAt = 136, kChecksumAt = 148, kChecksumLen = 8, kTypeAt = 156, kMagicAt = 257;
constexpr uint64_t kMaxMemberBytes = (uint64_t{1} << 33) - 1;  // 11 octal digits

// `value` as `digits` octal digits followed by a NUL, at `at`.
void PutOctal(uint64_t value, size_t digits, size_t at, std::array<char, kTarBlockBytes>* block) {
  for (size_t i = digits; i-- > 0; value >>= 3) (*block)[at + i] = static_cast<char>('0' + (value & 7));
  (*block)[at + digits] = '\0';
}

// The header's checksum: the sum of its bytes as unsigned, the checksum field counted as spaces.
uint64_t HeaderChecksum(const char* block) {
  uint64_t sum = 0;
  for (size_t i = 0; i < kTarBlockBytes; ++i) {
    const bool in_field = i >= kChecksumAt && i < kChecksumAt + kChecksumLen;
    sum += in_field ? static_cast<unsigned char>(' ') : static_cast<unsigned char>(block[i]);
  }
  return sum;
}

uint64_t ParseOctal(const char* field, size_t len, const std::string& path, uint64_t offset) {
  uint64_t value = 0;
  size_t i = 0;
  while (i < len && field[i] == ' ') ++i;
  bool any = false;
  for (; i < len && field[i] >= '0' && field[i] <= '7'; ++i) {
    value = value * 8 + static_cast<uint64_t>(field[i] - '0');
    any = true;
  }
  if (!any || (i < len && field[i] != '\0' && field[i] != ' '))
    throw std::runtime_error(StrCat("'", path, "': tar header at byte ", offset, " has a malformed number field"));
  return value;
}

uint64_t Padded(uint64_t size) { return (size + kTarBlockBytes - 1) / kTarBlockBytes * kTarBlockBytes; }

}  // namespace

uint64_t AppendTarMember(const std::string& name, std::string_view data, std::string* archive) {
  HANDFIT_CHECK(!name.empty() && name.size() <= kTarMaxNameBytes,
                "tar: member name " << Quoted(name) << " must have 1 to " << kTarMaxNameBytes << " bytes");
  for (char c : name)
    HANDFIT_CHECK(c > ' ' && c < 127, "tar: member name " << Quoted(name) << " has a byte outside printable ASCII");
  HANDFIT_CHECK(data.size() <= kMaxMemberBytes,
                "tar: member " << Quoted(name) << " has " << data.size() << " bytes (ustar: < 8 GiB)");
  std::array<char, kTarBlockBytes> header{};
  std::memcpy(header.data() + kNameAt, name.data(), name.size());
  PutOctal(0644, 7, kModeAt, &header);
  PutOctal(0, 7, kUidAt, &header);
  PutOctal(0, 7, kGidAt, &header);
  PutOctal(data.size(), kSizeLen - 1, kSizeAt, &header);
  PutOctal(0, 11, kMtimeAt, &header);
  header[kTypeAt] = '0';
  std::memcpy(header.data() + kMagicAt, "ustar\0" "00", 8);
  // Six octal digits, NUL, space: the form POSIX tar and GNU tar write.
  PutOctal(HeaderChecksum(header.data()), 6, kChecksumAt, &header);
  header[kChecksumAt + 7] = ' ';
  archive->append(header.data(), header.size());
  const uint64_t data_offset = archive->size();
  archive->append(data.data(), data.size());
  archive->append(Padded(data.size()) - data.size(), '\0');
  return data_offset;
}

void AppendTarEnd(std::string* archive) { archive->append(kTarEndBytes, '\0'); }

TarListing ListTarFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  in.seekg(0, std::ios::end);
  const uint64_t file_bytes = static_cast<uint64_t>(in.tellg());
  in.seekg(0);
  TarListing listing;
  std::array<char, kTarBlockBytes> block{};
  uint64_t at = 0;
  while (at + kTarBlockBytes <= file_bytes) {
    in.seekg(static_cast<std::streamoff>(at));
    if (!in.read(block.data(), block.size())) throw std::runtime_error(StrCat("read error in '", path, "' at byte ", at));
    if (std::all_of(block.begin(), block.end(), [](char c) { return c == '\0'; })) {
      listing.ended = true;
      break;
    }
    const uint64_t stored = ParseOctal(block.data() + kChecksumAt, kChecksumLen, path, at);
    if (stored != HeaderChecksum(block.data()))
      throw std::runtime_error(StrCat("'", path, "': tar header at byte ", at, " has a wrong checksum"));
    if (block[kTypeAt] != '0' && block[kTypeAt] != '\0')
      throw std::runtime_error(StrCat("'", path, "': tar member at byte ", at, " is not a regular file"));
    const uint64_t size = ParseOctal(block.data() + kSizeAt, kSizeLen, path, at);
    const uint64_t end = at + kTarBlockBytes + Padded(size);
    if (end > file_bytes) break;  // cut short: the member is incomplete
    TarMember member;
    member.name.assign(block.data() + kNameAt, strnlen(block.data() + kNameAt, kTarMaxNameBytes));
    member.data_offset = at + kTarBlockBytes;
    member.size = size;
    listing.members.push_back(std::move(member));
    listing.complete_bytes = end;
    at = end;
  }
  return listing;
}

std::string ReadFileRange(const std::string& path, uint64_t offset, uint64_t size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + path + "'");
  // Checked before allocating: a corrupt index may give any offset and size.
  std::error_code error;
  const uint64_t file_bytes = std::filesystem::file_size(path, error);
  if (error || offset > file_bytes || size > file_bytes - offset) {
    throw std::runtime_error(StrCat("'", path, "' is shorter than ", offset, " + ", size, " bytes"));
  }
  in.seekg(static_cast<std::streamoff>(offset));
  std::string bytes(size, '\0');
  if (!in.read(bytes.data(), static_cast<std::streamsize>(size)))
    throw std::runtime_error(StrCat("'", path, "' is shorter than ", offset + size, " bytes"));
  return bytes;
}

}  // namespace handfit::dataset
