#include "vision/storage_syntax.h"

#include <algorithm>
#include <memory>
#include <mutex>
#include <new>
#include <stdexcept>

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <nlohmann/json.hpp>
#include <yaml.h>

#include "core/check.h"
#include "core/json_error.h"

namespace handfit {
namespace {

constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";

std::string TooDeep(const std::string& what, const std::string& nested) {
  return StrCat(what, " nests ", nested, " more than ", kMaxStorageDepth,
                " levels deep: a calibration has three (file, matrix, data list)");
}

// OpenCV's header line "%YAML:1.0" is not YAML (a directive is "%YAML 1.1"), and libyaml takes
// YAML 1.1 and 1.2 only: the first line is blanked, so that line numbers stay the file's.
std::string WithoutYamlHeader(std::string_view text) {
  std::string yaml(text);
  const size_t start = yaml.rfind(kUtf8Bom, 0) == 0 ? kUtf8Bom.size() : 0;
  for (size_t i = start; i < yaml.size() && yaml[i] != '\n' && yaml[i] != '\r'; ++i) yaml[i] = ' ';
  return yaml;
}

std::string YamlError(const yaml_parser_t& parser, const std::string& what) {
  const std::string problem = parser.problem != nullptr ? parser.problem : "malformed YAML";
  if (parser.error == YAML_READER_ERROR) {  // bad bytes: libyaml knows only the offset
    return StrCat(what, " is not valid YAML: byte ", parser.problem_offset + 1, ": ", problem);
  }
  return StrCat(what, " is not valid YAML: line ", parser.problem_mark.line + 1, ", column ",
                parser.problem_mark.column + 1, ": ", problem);
}

void CheckYaml(std::string_view text, const std::string& what) {
  const std::string yaml = WithoutYamlHeader(text);
  yaml_parser_t parser;
  if (yaml_parser_initialize(&parser) == 0) throw std::bad_alloc();
  const std::unique_ptr<yaml_parser_t, void (*)(yaml_parser_t*)> parser_owner(&parser, yaml_parser_delete);
  yaml_parser_set_input_string(&parser, reinterpret_cast<const unsigned char*>(yaml.data()), yaml.size());
  int depth = 0;
  for (bool done = false; !done;) {
    yaml_event_t event;
    if (yaml_parser_parse(&parser, &event) == 0) throw std::runtime_error(YamlError(parser, what));
    const yaml_event_type_t type = event.type;
    const size_t line = event.start_mark.line + 1;
    yaml_event_delete(&event);
    if (type == YAML_MAPPING_START_EVENT || type == YAML_SEQUENCE_START_EVENT) {
      if (++depth > kMaxStorageDepth) throw std::runtime_error(TooDeep(what, "YAML maps and lists"));
    } else if (type == YAML_MAPPING_END_EVENT || type == YAML_SEQUENCE_END_EVENT) {
      --depth;
    } else if (type == YAML_ALIAS_EVENT) {
      throw std::runtime_error(StrCat(what, ": line ", line, ": a YAML alias (*name), which OpenCV cannot read"));
    }
    done = type == YAML_STREAM_END_EVENT;
  }
}

// Counts nesting and keeps the parser's reason; builds nothing.
class JsonDepthCheck : public nlohmann::json_sax<nlohmann::json> {
 public:
  std::string error;  // the parser's reason; empty while the text is well formed
  bool too_deep = false;

  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool key(string_t&) override { return true; }
  bool start_object(size_t) override { return Enter(); }
  bool end_object() override { return Leave(); }
  bool start_array(size_t) override { return Enter(); }
  bool end_array() override { return Leave(); }
  bool parse_error(size_t, const std::string&, const nlohmann::json::exception& e) override {
    error = JsonErrorReason(e);
    return false;
  }

 private:
  bool Enter() {
    too_deep = ++depth_ > kMaxStorageDepth;
    return !too_deep;
  }
  bool Leave() {
    --depth_;
    return true;
  }
  int depth_ = 0;
};

void CheckJson(std::string_view text, const std::string& what) {
  JsonDepthCheck check;
  nlohmann::json::sax_parse(text, &check);
  if (check.too_deep) throw std::runtime_error(TooDeep(what, "JSON objects and arrays"));
  if (!check.error.empty()) throw std::runtime_error(StrCat(what, " is not valid JSON: ", check.error));
}

// The deepest element below `node`; libxml2 has already refused documents deeper than 256.
int ElementDepth(const xmlNode* node) {
  int deepest = 0;
  for (const xmlNode* child = node->children; child != nullptr; child = child->next) {
    if (child->type == XML_ELEMENT_NODE) deepest = std::max(deepest, 1 + ElementDepth(child));
  }
  return deepest;
}

void CheckXml(std::string_view text, const std::string& what) {
  static std::once_flag init;
  std::call_once(init, xmlInitParser);
  const std::unique_ptr<xmlParserCtxt, void (*)(xmlParserCtxtPtr)> context(xmlNewParserCtxt(), xmlFreeParserCtxt);
  if (context == nullptr) throw std::bad_alloc();
  // No network, no messages on stderr (the error is read back below), entities left unexpanded.
  const int options = XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING;
  const std::unique_ptr<xmlDoc, void (*)(xmlDocPtr)> doc(
      xmlCtxtReadMemory(context.get(), text.data(), static_cast<int>(text.size()), "calibration", nullptr, options),
      xmlFreeDoc);
  if (doc == nullptr) {
    const xmlError* error = xmlCtxtGetLastError(context.get());
    std::string reason = error != nullptr && error->message != nullptr ? error->message : "malformed XML";
    while (!reason.empty() && reason.back() == '\n') reason.pop_back();
    throw std::runtime_error(
        StrCat(what, " is not valid XML: line ", error != nullptr ? error->line : 0, ": ", reason));
  }
  if (doc->intSubset != nullptr) {
    throw std::runtime_error(StrCat(what,
                                    ": an XML document type declaration (<!DOCTYPE>), which a calibration "
                                    "does not have"));
  }
  if (ElementDepth(reinterpret_cast<const xmlNode*>(doc.get())) > kMaxStorageDepth) {
    throw std::runtime_error(TooDeep(what, "XML elements"));
  }
}

}  // namespace

StorageFormat CheckStorageSyntax(std::string_view text, const std::string& what) {
  if (text.size() > kMaxStorageBytes) {
    throw std::runtime_error(StrCat(what, " holds ", text.size(), " bytes; a calibration is a few kilobytes (at most ",
                                    kMaxStorageBytes, " are read)"));
  }
  std::string_view body = text;
  if (body.rfind(kUtf8Bom, 0) == 0) body.remove_prefix(kUtf8Bom.size());
  if (body.rfind("%YAML", 0) == 0) {
    CheckYaml(text, what);
    return StorageFormat::kYaml;
  }
  if (!body.empty() && body.front() == '{') {
    CheckJson(body, what);
    return StorageFormat::kJson;
  }
  if (body.rfind("<?xml", 0) == 0) {
    CheckXml(body, what);
    return StorageFormat::kXml;
  }
  throw std::runtime_error(StrCat(what, body.empty() ? " is empty" : " is not an OpenCV FileStorage text",
                                  ": it must start with \"%YAML:1.0\" (YAML), \"{\" (JSON) or \"<?xml\" (XML)"));
}

}  // namespace handfit
