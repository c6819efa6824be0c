#pragma once
// Strict reading of JSON documents (config files, capture manifests): every error
// names the file, the JSON path (RFC 6901 pointer) and the bad value; unknown keys
// are errors. One reader for every JSON input, so all of them fail the same way.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "common/types/error.hpp"

namespace stipple::json {

// Parses a document; `source` names it in errors. Throws InputError.
nlohmann::json parse(std::string_view text, const std::string& source);
nlohmann::json parse_file(const std::filesystem::path& file);

class ObjectReader {
 public:
  // Throws unless `value` is an object. `path` is the pointer of `value` ("" for the root).
  ObjectReader(const nlohmann::json& value, std::string source, std::string path = "");

  bool has(std::string_view key) const { return value_->contains(key); }

  template <class T>
  T required(std::string_view key) {
    const nlohmann::json& v = at(key);
    return convert<T>(v, key);
  }
  template <class T>
  T optional(std::string_view key, T fallback) {
    if (!has(key)) {
      seen_.emplace(key);
      return fallback;
    }
    return required<T>(key);
  }
  // A number checked against [lo, hi].
  template <class T>
  T optional_in(std::string_view key, T fallback, T lo, T hi) {
    T v = optional<T>(key, fallback);
    if (v < lo || v > hi) fail(key, "must be in [" + num(lo) + ", " + num(hi) + "], got " + value_->at(key).dump());
    return v;
  }
  template <class T>
  T required_in(std::string_view key, T lo, T hi) {
    T v = required<T>(key);
    if (v < lo || v > hi) fail(key, "must be in [" + num(lo) + ", " + num(hi) + "], got " + value_->at(key).dump());
    return v;
  }
  // One of the listed strings.
  std::string optional_choice(std::string_view key, std::string fallback, const std::vector<std::string>& choices);

  ObjectReader object(std::string_view key);
  // Items of an array of objects.
  std::vector<ObjectReader> objects(std::string_view key);

  // Throws naming every key of the object that nobody asked for.
  void finish() const;

  [[noreturn]] void fail(std::string_view key, const std::string& problem) const;
  std::string pointer(std::string_view key) const;
  const std::string& source() const { return source_; }

 private:
  const nlohmann::json& at(std::string_view key);
  template <class T>
  static std::string num(T v) {
    if constexpr (std::is_floating_point_v<T>) {
      std::string s = std::to_string(v);
      s.erase(s.find_last_not_of('0') + 1);
      if (!s.empty() && s.back() == '.') s.pop_back();
      return s;
    } else {
      return std::to_string(v);
    }
  }
  template <class T>
  T convert(const nlohmann::json& v, std::string_view key) const {
    if constexpr (std::is_same_v<T, bool>) {
      if (!v.is_boolean()) fail(key, "expected true or false, got " + v.dump());
      return v.get<bool>();
    } else if constexpr (std::is_integral_v<T>) {
      if (!v.is_number_integer()) fail(key, "expected an integer, got " + v.dump());
      if (v.is_number_unsigned()) {
        const uint64_t u = v.get<uint64_t>();
        if (u > static_cast<uint64_t>(std::numeric_limits<T>::max())) fail(key, "out of range: " + v.dump());
        return static_cast<T>(u);
      }
      const int64_t i = v.get<int64_t>();
      if constexpr (std::is_unsigned_v<T>) {
        if (i < 0) fail(key, "expected a non-negative integer, got " + v.dump());
      } else {
        if (i < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
            i > static_cast<int64_t>(std::numeric_limits<T>::max()))
          fail(key, "out of range: " + v.dump());
      }
      return static_cast<T>(i);
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!v.is_number()) fail(key, "expected a number, got " + v.dump());
      return v.get<T>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!v.is_string()) fail(key, "expected a string, got " + v.dump());
      return v.get<std::string>();
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      if (!v.is_array()) fail(key, "expected an array of strings, got " + v.dump());
      std::vector<std::string> out;
      for (const auto& item : v) {
        if (!item.is_string()) fail(key, "expected an array of strings, got " + v.dump());
        out.push_back(item.get<std::string>());
      }
      return out;
    } else if constexpr (std::is_same_v<T, nlohmann::json>) {
      return v;
    } else {
      static_assert(sizeof(T) == 0, "unsupported JSON field type");
    }
  }

  const nlohmann::json* value_;
  std::string source_;
  std::string path_;
  std::set<std::string, std::less<>> seen_;
};

}  // namespace stipple::json
