#pragma once
// Reading JSON files with errors that name the file and the offending key.

#include <string>

#include <nlohmann/json.hpp>

namespace handfit {

using Json = nlohmann::json;

// Parses a JSON file. Throws std::runtime_error naming the file when it cannot be read or parsed.
Json ReadJsonFile(const std::string& path);

// Writes `value` (pretty-printed, trailing newline) to `path` as WriteOutputFile does
// (core/output_file.h): a file is replaced atomically, a device, FIFO or "-" is written as a
// stream. Throws std::runtime_error on failure.
void WriteJsonFile(const std::string& path, const Json& value);

// Writes text to `path` as WriteOutputFile does.
void WriteTextFile(const std::string& path, const std::string& text);

// Throws std::invalid_argument "<context>: unknown key 'k' (allowed: ...)" for keys of `object`
// outside `allowed`. Catching typos in config files is worth the strictness.
void CheckKnownKeys(const Json& object, std::initializer_list<const char*> allowed, const std::string& context);

// The number at `object[key]`, with a clear error when absent or not a number.
double RequireNumber(const Json& object, const std::string& key, const std::string& context);

}  // namespace handfit
