#include "core/output_file.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include "core/check.h"

namespace handfit {
namespace {

std::string SystemError(int error) { return std::strerror(error); }

bool StartsWith(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

// Writes all of `text` to `fd`, through short writes and signals.
void WriteAll(int fd, std::string_view text, const std::string& path) {
  const char* data = text.data();
  size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw std::runtime_error(StrCat("write to '", path, "' failed: ", SystemError(errno)));
    data += n;
    left -= static_cast<size_t>(n);
  }
}

// An fd opened for writing a stream (device, FIFO, socket), never created or truncated.
int OpenStream(const std::string& path) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(StrCat("cannot open '", path, "' for writing: ", SystemError(errno)));
  return fd;
}

void CloseChecked(int fd, const std::string& path) {
  if (::close(fd) != 0 && errno != EINTR) {
    throw std::runtime_error(StrCat("write to '", path, "' failed on close: ", SystemError(errno)));
  }
}

// The file a rename must replace: `path` itself, or what a symlink at `path` names (so the link
// stays a link).
std::filesystem::path RenameTarget(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_symlink(std::filesystem::symlink_status(path, error))) {
    std::filesystem::path resolved = std::filesystem::weakly_canonical(path, error);
    if (!error) return resolved;
  }
  return path;
}

// A temporary beside `target` that no other process or call shares: pid, a per-process counter,
// created exclusively (a stale one of a dead process with a reused pid is stepped over).
int CreateTemporary(const std::filesystem::path& target, std::string* tmp_path) {
  static std::atomic<unsigned long> counter{0};
  for (int attempt = 0; attempt < 100; ++attempt) {
    std::filesystem::path tmp = target.parent_path() / StrCat(".", target.filename().string(), ".", ::getpid(), "-",
                                                              counter.fetch_add(1), ".tmp");
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      *tmp_path = tmp.string();
      return fd;
    }
    if (errno != EEXIST) {
      throw std::runtime_error(StrCat("cannot write '", target.string(), "': cannot create a file in its folder '",
                                      target.parent_path().string(), "': ", SystemError(errno)));
    }
  }
  throw std::runtime_error(StrCat("cannot write '", target.string(), "': no free temporary name beside it"));
}

void WriteFileAtomically(const std::string& path, std::string_view text) {
  const std::filesystem::path target = RenameTarget(path);
  std::string tmp;
  const int fd = CreateTemporary(target.parent_path().empty() ? std::filesystem::path(".") / target : target, &tmp);
  try {
    struct stat existing {};
    // A replaced file keeps its permissions.
    if (::stat(target.c_str(), &existing) == 0) ::fchmod(fd, existing.st_mode & 07777);
    WriteAll(fd, text, path);
    CloseChecked(fd, path);
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), target.c_str()) != 0) {
    const int error = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(StrCat("cannot write '", path, "': ", SystemError(error)));
  }
}

}  // namespace

bool IsStdoutPath(const std::string& path) {
  return path == "-" || path == "/dev/stdout" || path == "/dev/fd/1" || path == "/proc/self/fd/1";
}

OutputKind OutputKindOf(const std::string& path) {
  HANDFIT_CHECK(!path.empty(), "output path is empty");
  if (IsStdoutPath(path)) return OutputKind::kStdout;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    HANDFIT_CHECK(!S_ISDIR(st.st_mode), "output '" << path << "' is a directory (give a file name in it)");
    if (!S_ISREG(st.st_mode)) return OutputKind::kStream;
  }
  if (StartsWith(path, "/dev/") || StartsWith(path, "/proc/")) return OutputKind::kStream;
  return OutputKind::kFile;
}

void WriteOutputFile(const std::string& path, std::string_view text) {
  switch (OutputKindOf(path)) {
    case OutputKind::kStdout:
      std::cout.flush();
      WriteAll(STDOUT_FILENO, text, path);
      return;
    case OutputKind::kStream: {
      const int fd = OpenStream(path);
      try {
        WriteAll(fd, text, path);
      } catch (...) {
        ::close(fd);
        throw;
      }
      CloseChecked(fd, path);
      return;
    }
    case OutputKind::kFile: WriteFileAtomically(path, text); return;
  }
}

LineOutput::LineOutput(const std::string& path) : path_(path) {
  switch (OutputKindOf(path)) {
    case OutputKind::kStdout:
      std::cout.flush();
      fd_ = STDOUT_FILENO;
      return;
    case OutputKind::kStream:
      fd_ = OpenStream(path);
      owns_fd_ = true;
      return;
    case OutputKind::kFile: break;
  }
  // Not O_TRUNC: a file another run is writing must not be emptied before its lock is seen.
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0666);
  if (fd_ < 0) throw std::runtime_error(StrCat("cannot write '", path, "': ", SystemError(errno)));
  owns_fd_ = true;
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    if (error == EWOULDBLOCK) {
      throw std::runtime_error(StrCat("cannot write '", path, "': another process is writing it"));
    }
    throw std::runtime_error(StrCat("cannot lock '", path, "': ", SystemError(error)));
  }
  if (::ftruncate(fd_, 0) != 0) {
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error(StrCat("cannot truncate '", path, "': ", SystemError(error)));
  }
}

LineOutput::~LineOutput() {
  if (owns_fd_ && fd_ >= 0) ::close(fd_);
}

void LineOutput::Write(std::string_view text) {
  HANDFIT_CHECK(fd_ >= 0, "write to '" << path_ << "' after it was closed");
  WriteAll(fd_, text, path_);
}

void LineOutput::Close() {
  if (fd_ < 0) return;
  const int fd = fd_;
  fd_ = -1;
  if (owns_fd_) CloseChecked(fd, path_);
}

}  // namespace handfit
