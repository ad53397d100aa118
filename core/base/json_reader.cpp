// JSON file reading and field access with precise error messages.
#include "base/json_reader.h"

#include <cmath>
#include <set>
#include <vector>

#include "base/error.h"
#include "base/file_io.h"

namespace hipnav {
namespace {

// nlohmann's messages start with "[json.exception.parse_error.101] ": the user needs only the rest.
std::string withoutExceptionTag(const std::string& what) {
  const auto close = what.find("] ");
  return what.rfind("[json.exception", 0) == 0 && close != std::string::npos ? what.substr(close + 2) : what;
}

}  // namespace

nlohmann::json readJsonFile(const std::filesystem::path& file) {
  return parseJsonText(readFileContent(file), file.string());
}

nlohmann::json parseJsonText(const std::string& text, const std::string& source) {
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw FormatError(source, "", "file is empty");
  // nlohmann keeps the last of duplicated keys without a word; a plan or a measurement given twice is refused.
  std::vector<std::set<std::string>> keys;
  const nlohmann::json::parser_callback_t refuse_duplicates = [&](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    if (event == nlohmann::json::parse_event_t::object_start) {
      keys.emplace_back();
    } else if (event == nlohmann::json::parse_event_t::object_end) {
      keys.pop_back();
    } else if (event == nlohmann::json::parse_event_t::key && !keys.back().insert(parsed.get<std::string>()).second) {
      throw FormatError(source, parsed.get<std::string>(), "this key is given twice in one object");
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text, refuse_duplicates);
  } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for overflowing numbers
    throw FormatError(source, "", "not valid JSON: " + withoutExceptionTag(e.what()));
  }
}

void writeJsonFile(const std::filesystem::path& file, const nlohmann::json& value) {
  writeFileAtomically(file, value.dump(2) + "\n");
}

const char* jsonTypeName(const nlohmann::json& value) { return value.type_name(); }

double readFiniteNumber(const nlohmann::json& value, const std::string& file, const std::string& field) {
  if (!value.is_number()) throw FormatError(file, field, std::string("expected a number, got ") + value.type_name());
  const double number = value.get<double>();
  if (!std::isfinite(number)) throw FormatError(file, field, "number is not finite");
  return number;
}

Eigen::Vector3d readVector3(const nlohmann::json& value, const std::string& file, const std::string& field) {
  if (!value.is_array() || value.size() != 3) {
    std::string got = value.is_array() ? "an array of " + std::to_string(value.size()) : value.type_name();
    throw FormatError(file, field, "expected an array of 3 numbers, got " + got);
  }
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = readFiniteNumber(value[i], file, field + "[" + std::to_string(i) + "]");
  return v;
}

JsonObjectReader::JsonObjectReader(const nlohmann::json& value, std::string file, std::string path)
    : value_(&value), file_(std::move(file)), path_(std::move(path)) {
  if (!value.is_object())
    throw FormatError(file_, path_, std::string("expected an object, got ") + value.type_name());
}

std::string JsonObjectReader::fieldPath(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

void JsonObjectReader::fail(std::string_view key, const std::string& reason) const {
  throw FormatError(file_, fieldPath(key), reason);
}

bool JsonObjectReader::has(std::string_view key) const {
  read_.emplace(key);
  return value_->contains(key) && !(*value_)[std::string(key)].is_null();
}

const nlohmann::json& JsonObjectReader::required(std::string_view key) const {
  read_.emplace(key);
  const auto it = value_->find(key);
  if (it == value_->end() || it->is_null()) fail(key, "missing");
  return *it;
}

double JsonObjectReader::number(std::string_view key) const {
  return readFiniteNumber(required(key), file_, fieldPath(key));
}

double JsonObjectReader::number(std::string_view key, double fallback) const {
  return has(key) ? number(key) : fallback;
}

int JsonObjectReader::integer(std::string_view key) const {
  const nlohmann::json& v = required(key);
  if (!v.is_number_integer()) fail(key, std::string("expected an integer, got ") + v.type_name());
  const auto value = v.get<long long>();
  if (value < INT32_MIN || value > INT32_MAX) fail(key, "integer out of range");
  return static_cast<int>(value);
}

std::string JsonObjectReader::string(std::string_view key) const {
  const nlohmann::json& v = required(key);
  if (!v.is_string()) fail(key, std::string("expected a string, got ") + v.type_name());
  return v.get<std::string>();
}

std::string JsonObjectReader::string(std::string_view key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

bool JsonObjectReader::boolean(std::string_view key, bool fallback) const {
  if (!has(key)) return fallback;
  const nlohmann::json& v = required(key);
  if (!v.is_boolean()) fail(key, std::string("expected true or false, got ") + v.type_name());
  return v.get<bool>();
}

Eigen::Vector3d JsonObjectReader::vector3(std::string_view key) const {
  return readVector3(required(key), file_, fieldPath(key));
}

JsonObjectReader JsonObjectReader::object(std::string_view key) const {
  return JsonObjectReader(required(key), file_, fieldPath(key));
}

std::optional<JsonObjectReader> JsonObjectReader::optionalObject(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return object(key);
}

const nlohmann::json& JsonObjectReader::array(std::string_view key) const {
  const nlohmann::json& v = required(key);
  if (!v.is_array()) fail(key, std::string("expected an array, got ") + v.type_name());
  return v;
}

std::vector<std::string> JsonObjectReader::unreadKeys() const {
  std::vector<std::string> keys;
  for (const auto& [key, _] : value_->items())
    if (!read_.count(key)) keys.push_back(fieldPath(key));
  return keys;
}

}  // namespace hipnav
