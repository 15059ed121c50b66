#include "core/json_io.h"

#include <fstream>
#include <sstream>

#include "core/check.h"
#include "core/input_file.h"
#include "core/json_error.h"
#include "core/output_file.h"

namespace handfit {

Json ReadJsonFile(const std::string& path) {
  CheckInputFile(path, "JSON file");
  std::ifstream in(path);
  if (!in) throw std::runtime_error(StrCat("cannot open '", path, "'"));
  std::stringstream buffer;
  buffer << in.rdbuf();
  try {
    return Json::parse(buffer.str());
  } catch (const Json::exception& e) {  // parse_error, and out_of_range for a number like 1e999
    throw std::runtime_error(StrCat("malformed JSON in '", path, "': ", JsonErrorReason(e)));
  }
}

void WriteTextFile(const std::string& path, const std::string& text) { WriteOutputFile(path, text); }

void WriteJsonFile(const std::string& path, const Json& value) { WriteTextFile(path, value.dump(2) + "\n"); }

void CheckKnownKeys(const Json& object, std::initializer_list<const char*> allowed, const std::string& context) {
  HANDFIT_CHECK(object.is_object(), context << ": expected a JSON object, got " << object.type_name());
  for (const auto& [key, value] : object.items()) {
    bool known = false;
    for (const char* a : allowed) known = known || key == a;
    if (!known) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      HANDFIT_CHECK(false, context << ": unknown key '" << key << "' (allowed: " << list << ")");
    }
  }
}

double RequireNumber(const Json& object, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(object.contains(key), context << ": missing key '" << key << "'");
  const Json& v = object.at(key);
  HANDFIT_CHECK(v.is_number(), context << ": '" << key << "' must be a number, got " << v.type_name());
  return v.get<double>();
}

}  // namespace handfit
