#include "core/input_file.h"

#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <stdexcept>
#include <sys/stat.h>
#include <unistd.h>

#include "core/check.h"

namespace handfit {

void CheckInputFile(const std::string& path, const std::string& what) {
  if (path.empty()) throw std::runtime_error(StrCat(what, ": no file given"));
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    throw std::runtime_error(StrCat("cannot open ", what, " '", path, "': ", std::strerror(errno)));
  }
  if (S_ISDIR(st.st_mode)) throw std::runtime_error(StrCat(what, " '", path, "' is a directory, not a file"));
  if (::access(path.c_str(), R_OK) != 0) {
    throw std::runtime_error(StrCat("cannot open ", what, " '", path, "': ", std::strerror(errno)));
  }
}

}  // namespace handfit
