#include "common/json/json_reader.hpp"

#include <gtest/gtest.h>

namespace stipple::json {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(JsonReader, NamesFilePointerAndValue) {
  const auto doc = parse(R"({"a": {"b": -3}})", "x.json");
  ObjectReader r(doc, "x.json");
  auto a = r.object("a");
  EXPECT_EQ(error_of([&] { a.required_in<int>("b", 1, 10); }), "x.json: /a/b: must be in [1, 10], got -3");
}

TEST(JsonReader, TypeErrorsQuoteTheValue) {
  const auto doc = parse(R"({"n": "12", "f": true, "s": 4})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(error_of([&] { r.required<int>("n"); }), "x.json: /n: expected an integer, got \"12\"");
  EXPECT_EQ(error_of([&] { r.required<double>("f"); }), "x.json: /f: expected a number, got true");
  EXPECT_EQ(error_of([&] { r.required<std::string>("s"); }), "x.json: /s: expected a string, got 4");
  EXPECT_EQ(error_of([&] { r.required<uint64_t>("missing"); }), "x.json: /missing: missing required field");
}

TEST(JsonReader, NegativeForUnsignedAndOverflow) {
  const auto doc = parse(R"({"u": -1, "i": 99999999999})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(error_of([&] { r.required<uint64_t>("u"); }), "x.json: /u: expected a non-negative integer, got -1");
  EXPECT_EQ(error_of([&] { r.required<int>("i"); }), "x.json: /i: out of range: 99999999999");
}

// Found by fuzzing (tests/fuzz/regressions/*/number-overflow-*): nlohmann throws
// out_of_range, not parse_error, for a number beyond double's range.
TEST(JsonReader, NumberBeyondDoubleIsAnInputError) {
  EXPECT_EQ(error_of([] { parse(R"({"a": 1e999})", "x.json"); }),
            "x.json: invalid JSON (number overflow parsing '1e999')");
}

TEST(JsonReader, UnknownKeysAreErrors) {
  const auto doc = parse(R"({"known": 1, "typo": 2})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(r.required<int>("known"), 1);
  EXPECT_EQ(error_of([&] { r.finish(); }), "x.json: /typo: unknown key");
}

TEST(JsonReader, OptionalKeysCountAsSeen) {
  const auto doc = parse(R"({})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(r.optional<int>("a", 7), 7);
  EXPECT_NO_THROW(r.finish());
}

TEST(JsonReader, ChoicesListTheAlternatives) {
  const auto doc = parse(R"({"mode": "fastest"})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(error_of([&] {
              r.optional_choice("mode", "a", {"a", "b"});
            }),
            "x.json: /mode: must be one of a, b, got \"fastest\"");
}

TEST(JsonReader, ArraysOfObjectsIndexThePointer) {
  const auto doc = parse(R"({"items": [{"a": 1}, 5]})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(error_of([&] { r.objects("items"); }), "x.json: /items/1: expected an object, got 5");
}

TEST(JsonReader, ParseErrorsGiveLineAndColumn) {
  const std::string e = error_of([] { parse("{\n  \"a\": 1,\n  oops\n}", "bad.json"); });
  EXPECT_EQ(e.rfind("bad.json:3:", 0), 0u) << e;
  EXPECT_NE(e.find("invalid JSON"), std::string::npos) << e;
}

TEST(JsonReader, PointerEscapesSlashAndTilde) {
  const auto doc = parse(R"({"a/b~c": "x"})", "x.json");
  ObjectReader r(doc, "x.json");
  EXPECT_EQ(error_of([&] { r.required<int>("a/b~c"); }), "x.json: /a~1b~0c: expected an integer, got \"x\"");
}

}  // namespace
}  // namespace stipple::json
