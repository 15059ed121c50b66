#pragma once
// The dataset's own JSON files (manifest, shard and tar indexes) read by field name and type, so
// that a malformed entry is reported with its file and key (`where`) instead of nlohmann's raw
// type_error. Each throws std::invalid_argument.

#include <cstdint>
#include <string>

#include "core/check.h"
#include "core/json_io.h"

namespace handfit::dataset {

inline const Json& Field(const Json& object, const std::string& key, const std::string& where) {
  HANDFIT_CHECK(object.is_object(), where << " must be an object, got " << ShownJson(object));
  HANDFIT_CHECK(object.contains(key), where << ": missing key " << Quoted(key));
  return object[key];
}

inline const Json& ArrayField(const Json& object, const std::string& key, const std::string& where) {
  const Json& value = Field(object, key, where);
  HANDFIT_CHECK(value.is_array(), where << ": " << Quoted(key) << " must be an array, got " << value.type_name());
  return value;
}

inline std::string StringField(const Json& object, const std::string& key, const std::string& where) {
  const Json& value = Field(object, key, where);
  HANDFIT_CHECK(value.is_string(), where << ": " << Quoted(key) << " must be a string, got " << ShownJson(value));
  return value.get<std::string>();
}

inline uint64_t UnsignedField(const Json& object, const std::string& key, const std::string& where) {
  const Json& value = Field(object, key, where);
  HANDFIT_CHECK(value.is_number_unsigned(),
                where << ": " << Quoted(key) << " must be a non-negative integer, got " << ShownJson(value));
  return value.get<uint64_t>();
}

}  // namespace handfit::dataset
