#pragma once
// SHA-256 (OpenSSL's EVP implementation) for the dataset manifest's per-file checksums.

#include <cstdint>
#include <string>
#include <string_view>

namespace handfit::dataset {

// Lower-case hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);
// Lower-case hex SHA-256 of a file's contents; throws std::runtime_error naming the file when it
// cannot be read.
std::string Sha256FileHex(const std::string& path);

}  // namespace handfit::dataset
