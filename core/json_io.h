#pragma once
// Reading JSON files with errors that name the file and the offending key.

#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "core/check.h"

namespace handfit {

using Json = nlohmann::json;

// Text that is not JSON; what() is the reason alone ("number overflow parsing '1e999'"), for
// the caller to put after the file or line it names.
class JsonSyntaxError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

// The bytes a parsed copy of `text` needs at its peak, from a pass over the text that builds
// nothing: each value's slot (a growing array holds up to three per element while it moves),
// each object member's tree node and key, each string longer than the in-place buffer, and the
// stack the library's destructor allocates to take the value apart. Throws JsonSyntaxError.
size_t JsonParsedBytes(std::string_view text);

// Parses JSON text as nlohmann's parser does, but first asks the allocator for
// JsonParsedBytes(text) and gives it back: without it, running out of memory midway makes the
// library's destructor allocate while an exception unwinds, and the process aborts. So a text
// too big for memory throws std::bad_alloc before anything is built (the CLI prints its
// out-of-memory line); text that is not JSON throws JsonSyntaxError with the reason.
Json ParseJson(std::string_view text);

// Parses a JSON file. Throws std::runtime_error naming the file when it cannot be read or parsed.
Json ReadJsonFile(const std::string& path);

// Writes `value` (pretty-printed, trailing newline) to `path` as WriteOutputFile does
// (core/output_file.h): a file is replaced atomically, a device, FIFO or "-" is written as a
// stream. Throws std::runtime_error on failure.
void WriteJsonFile(const std::string& path, const Json& value);

// Writes text to `path` as WriteOutputFile does.
void WriteTextFile(const std::string& path, const std::string& text);

// `value` as JSON text for a message, shortened as Abbreviated does (core/check.h).
inline std::string ShownJson(const Json& value) { return Abbreviated(value.dump()); }

// Throws std::invalid_argument "<context>: unknown key 'k' (allowed: ...)" for keys of `object`
// outside `allowed`. Catching typos in config files is worth the strictness.
void CheckKnownKeys(const Json& object, std::initializer_list<const char*> allowed, const std::string& context);

// The number at `object[key]`, with a clear error when absent or not a number.
double RequireNumber(const Json& object, const std::string& key, const std::string& context);

}  // namespace handfit
