#pragma once
// Writing a command's outputs without destroying what the path names, and without leaving
// half-written files behind.
//
// What a path is decides how it is written (OutputKindOf):
//   "-", /dev/stdout, /dev/fd/1, /proc/self/fd/1     the process's standard output
//   a character or block device, a FIFO, a socket, or any path under /dev/ or /proc/
//                                                     opened and written as a stream, never replaced
//   a directory                                       refused (std::invalid_argument naming it)
//   a regular file, or nothing yet (a symlink is followed to what it names)
//                                                     a file: WriteOutputFile replaces it atomically
//                                                     through a temporary of its own in the same
//                                                     folder (unique per process and call, so
//                                                     concurrent writers never share one, and removed
//                                                     on failure); LineOutput writes it in place,
//                                                     locked against a second writer
//
// Failures (a missing folder, no permission, a full disk, /dev/full) throw std::runtime_error
// naming the path and the system's reason.

#include <string>
#include <string_view>

namespace handfit {

enum class OutputKind { kStdout, kStream, kFile };

// How `path` would be written. Throws std::invalid_argument for "" and for a directory.
OutputKind OutputKindOf(const std::string& path);

// True when `path` is the process's standard output: a command then prints its own messages to
// stderr, so that they do not mix with the data.
bool IsStdoutPath(const std::string& path);

// Writes `text` to `path` as a whole (see the top of this file).
void WriteOutputFile(const std::string& path, std::string_view text);

// An output written piece by piece as results are computed (JSON Lines): each Write reaches the
// file at once, so memory stays bounded and a run that is killed keeps every line written before.
// A regular file is truncated and written in place under an exclusive lock (flock): a second
// writer of the same path is refused with a clear error instead of interleaving its lines.
class LineOutput {
 public:
  explicit LineOutput(const std::string& path);
  ~LineOutput();
  LineOutput(const LineOutput&) = delete;
  LineOutput& operator=(const LineOutput&) = delete;

  // Writes `text` through to the file. Throws std::runtime_error when the write fails.
  void Write(std::string_view text);
  // Closes the file; throws std::runtime_error when closing reports an error. Idempotent.
  void Close();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
  bool owns_fd_ = false;
};

}  // namespace handfit
