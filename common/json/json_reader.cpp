#include "common/json/json_reader.hpp"

#include <fstream>
#include <sstream>

namespace stipple::json {
namespace {

// RFC 6901 escaping of one reference token.
std::string escape_token(std::string_view key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

}  // namespace

nlohmann::json parse(std::string_view text, const std::string& source) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is the offset where parsing failed; turn it into line:column.
    size_t line = 1, col = 1;
    for (size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    if (auto p = what.find("parse error"); p != std::string::npos) what = what.substr(p);
    throw InputError(source + ":" + std::to_string(line) + ":" + std::to_string(col), "invalid JSON (" + what + ")");
  } catch (const nlohmann::json::exception& e) {
    // Not a parse_error: a number beyond double's range ("1e999") is out_of_range.406,
    // which carries no position (found by fuzz_calibration_message).
    std::string what = e.what();
    if (auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    throw InputError(source, "invalid JSON (" + what + ")");
  }
}

nlohmann::json parse_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string(), "cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), file.string());
}

ObjectReader::ObjectReader(const nlohmann::json& value, std::string source, std::string path)
    : value_(&value), source_(std::move(source)), path_(std::move(path)) {
  if (!value.is_object())
    throw InputError(source_ + ": " + (path_.empty() ? "/" : path_), "expected an object, got " + value.dump());
}

std::string ObjectReader::pointer(std::string_view key) const {
  return path_ + "/" + escape_token(key);
}

void ObjectReader::fail(std::string_view key, const std::string& problem) const {
  throw InputError(source_ + ": " + (key.empty() ? (path_.empty() ? "/" : path_) : pointer(key)), problem);
}

const nlohmann::json& ObjectReader::at(std::string_view key) {
  auto it = value_->find(key);
  if (it == value_->end()) fail(key, "missing required field");
  seen_.emplace(key);
  return *it;
}

std::string ObjectReader::optional_choice(std::string_view key, std::string fallback,
                                          const std::vector<std::string>& choices) {
  std::string v = optional<std::string>(key, std::move(fallback));
  for (const auto& c : choices)
    if (c == v) return v;
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
  fail(key, "must be one of " + list + ", got \"" + v + "\"");
}

ObjectReader ObjectReader::object(std::string_view key) {
  const nlohmann::json& v = at(key);
  if (!v.is_object()) fail(key, "expected an object, got " + v.dump());
  return ObjectReader(v, source_, pointer(key));
}

std::vector<ObjectReader> ObjectReader::objects(std::string_view key) {
  const nlohmann::json& v = at(key);
  if (!v.is_array()) fail(key, "expected an array, got " + v.dump());
  std::vector<ObjectReader> out;
  out.reserve(v.size());
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string p = pointer(key) + "/" + std::to_string(i);
    if (!v[i].is_object()) throw InputError(source_ + ": " + p, "expected an object, got " + v[i].dump());
    out.emplace_back(v[i], source_, p);
  }
  return out;
}

void ObjectReader::finish() const {
  for (auto it = value_->begin(); it != value_->end(); ++it)
    if (!seen_.contains(it.key())) fail(it.key(), "unknown key");
}

}  // namespace stipple::json
