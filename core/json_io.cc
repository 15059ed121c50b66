#include "core/json_io.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <new>
#include <sstream>
#include <vector>

#include "core/check.h"
#include "core/input_file.h"
#include "core/json_error.h"
#include "core/output_file.h"

namespace handfit {

namespace {

// Counts what the parsed value will hold (JsonParsedBytes); builds nothing.
class SizeCounter : public nlohmann::json_sax<Json> {
 public:
  bool null() override { return Value(); }
  bool boolean(bool /*unused*/) override { return Value(); }
  bool number_integer(number_integer_t /*unused*/) override { return Value(); }
  bool number_unsigned(number_unsigned_t /*unused*/) override { return Value(); }
  bool number_float(number_float_t /*unused*/, const string_t& /*unused*/) override { return Value(); }
  bool string(string_t& s) override { return Value() && Text(s.size()); }
  bool binary(binary_t& b) override { return Value() && Text(b.size()); }
  bool start_object(size_t /*unused*/) override { return Value() && Open(false); }
  bool key(string_t& k) override {
    bytes_ += kMemberNodeBytes - kSlotBytes;  // the member's value adds its slot
    return Text(k.size());
  }
  bool end_object() override { return Close(); }
  bool start_array(size_t /*unused*/) override { return Value() && Open(true); }
  bool end_array() override { return Close(); }
  bool parse_error(size_t /*unused*/, const std::string& /*unused*/, const nlohmann::detail::exception& e) override {
    reason_ = JsonErrorReason(e);
    return false;
  }
  // The lexer holds the longest token twice (its value and its raw text, each in a buffer that
  // grows by doubling) while the parsed value takes its own copy.
  size_t bytes() const { return bytes_ + 4 * (longest_text_ + 1); }
  const std::string& reason() const { return reason_; }

 private:
  static constexpr size_t kSlotBytes = sizeof(Json);  // 16: a value in place
  static constexpr size_t kHeapBlockBytes = 16;       // malloc's header and rounding
  static constexpr size_t kMemberNodeBytes = 48 + sizeof(std::string) + sizeof(Json) + kHeapBlockBytes;
  static constexpr size_t kContainerBytes = 64 + kHeapBlockBytes;  // the vector or map object
  static constexpr size_t kInPlaceChars = 15;                      // std::string's short buffer

  bool Value() {
    // In an array, a slot the vector may hold three times over while it grows and moves; one
    // more for the destructor's stack.
    const bool in_array = !in_array_.empty() && in_array_.back();
    bytes_ += (in_array ? 3 : 1) * kSlotBytes + kSlotBytes;
    return true;
  }
  bool Text(size_t length) {
    longest_text_ = std::max(longest_text_, length);
    if (length > kInPlaceChars) bytes_ += sizeof(std::string) + length + 1 + kHeapBlockBytes;
    return true;
  }
  bool Open(bool array) {
    bytes_ += kContainerBytes;
    in_array_.push_back(array);
    return true;
  }
  bool Close() {
    in_array_.pop_back();
    return true;
  }

  size_t bytes_ = 0;
  size_t longest_text_ = 0;
  std::vector<bool> in_array_;
  std::string reason_;
};

}  // namespace

size_t JsonParsedBytes(std::string_view text) {
  SizeCounter counter;
  if (!Json::sax_parse(text, &counter)) throw JsonSyntaxError(counter.reason());
  return counter.bytes();
}

Json ParseJson(std::string_view text) {
  const size_t bytes = JsonParsedBytes(text);
  void* room = std::malloc(bytes);  // NOLINT(cppcoreguidelines-no-malloc): a probe, never written to
  if (room == nullptr) throw std::bad_alloc();
  std::free(room);  // NOLINT(cppcoreguidelines-no-malloc)
  try {
    return Json::parse(text);
  } catch (const Json::exception& e) {  // the counting pass accepted it: not expected
    throw JsonSyntaxError(JsonErrorReason(e));
  }
}

Json ReadJsonFile(const std::string& path) {
  CheckInputFile(path, "JSON file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(StrCat("cannot open '", path, "'"));
  std::stringstream buffer;
  buffer << in.rdbuf();
  try {
    return ParseJson(buffer.view());
  } catch (const JsonSyntaxError& e) {  // a syntax error, or a number like 1e999
    throw std::runtime_error(StrCat("malformed JSON in '", path, "': ", e.what()));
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
      HANDFIT_CHECK(false, context << ": unknown key " << Quoted(key) << " (allowed: " << list << ")");
    }
  }
}

double RequireNumber(const Json& object, const std::string& key, const std::string& context) {
  HANDFIT_CHECK(object.contains(key), context << ": missing key " << Quoted(key));
  const Json& v = object.at(key);
  HANDFIT_CHECK(v.is_number(), context << ": " << Quoted(key) << " must be a number, got " << v.type_name());
  return v.get<double>();
}

}  // namespace handfit
