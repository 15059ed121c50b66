#pragma once
// Checks on a file a command reads, before it is opened: so that a directory, a missing file or
// an unreadable one gives an error naming it instead of an empty read.

#include <string>

namespace handfit {

// Throws std::runtime_error "cannot open <what> 'path': <reason>" or "<what> 'path' is a
// directory, not a file" when `path` does not exist, is a directory,
// or cannot be opened for reading. Devices and FIFOs are accepted (a stream may be read).
void CheckInputFile(const std::string& path, const std::string& what);

}  // namespace handfit
