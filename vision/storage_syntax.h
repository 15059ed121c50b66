#pragma once
// The syntax of an OpenCV FileStorage text, checked by a hardened parser of its format before
// OpenCV's own reader sees it. OpenCV's readers are not built for hostile input: fuzzing found
// malformed YAML on which `cv::FileStorage::open` never returns, and they recurse once per nesting
// level without a limit. libyaml, nlohmann json and libxml2 report such text as an error with its
// line instead, so OpenCV only ever reads text that is well formed and shallow.

#include <string>
#include <string_view>

namespace handfit {

enum class StorageFormat { kYaml, kJson, kXml };

// The largest text accepted, and the deepest nesting of maps and lists (or XML elements). A
// calibration is a few kilobytes and nests three levels (file, matrix, data list).
constexpr size_t kMaxStorageBytes = size_t{1} << 20;
constexpr int kMaxStorageDepth = 8;

// The format of `text`, told apart as OpenCV does (after an optional UTF-8 byte-order mark:
// "%YAML", "{" or "<?xml"), once a strict parser of that format accepted the text. Throws
// std::runtime_error "<what> is not valid YAML: line 4, column 6: could not find expected ':'" (or
// names the size, the depth or the missing signature) otherwise.
StorageFormat CheckStorageSyntax(std::string_view text, const std::string& what);

}  // namespace handfit
