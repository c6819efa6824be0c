#include "tools/ply.hpp"

#include <gtest/gtest.h>

#include <cstring>

#include "common/types/error.hpp"
#include "tests/support/test_support.hpp"

namespace stipple::tools {
namespace {

TEST(Ply, RoundTripAndHeader) {
  test::TempDir tmp;
  const std::vector<Sample> s = {{1, 2, 3, 0, 0, -1, 0.5f, 10, 20, 2}, {4, 5, 6, 0, 1, 0, 0.25f, 30, 40, 0}};
  write_ply(tmp / "a.ply", s, {"hello"});
  const std::string text = test::read_text(tmp / "a.ply");
  EXPECT_EQ(text.rfind("ply\nformat binary_little_endian 1.0\ncomment hello\nelement vertex 2\n", 0), 0u);
  EXPECT_NE(text.find("property float radius\nproperty float u\nproperty float v\nproperty uchar class\nend_header\n"),
            std::string::npos);
  const PlyCloud back = read_ply(tmp / "a.ply");
  ASSERT_EQ(back.samples.size(), 2u);
  EXPECT_EQ(std::memcmp(back.samples.data(), s.data(), sizeof(Sample) * 2), 0);
  EXPECT_EQ(back.comments, std::vector<std::string>{"hello"});
  EXPECT_EQ(text.size(), text.find("end_header\n") + 11 + 2 * 37);
}

TEST(Ply, TruncatedFileIsAnError) {
  test::TempDir tmp;
  write_ply(tmp / "a.ply", {{1, 2, 3, 0, 0, -1, 0.5f, 10, 20, 2}}, {});
  std::string t = test::read_text(tmp / "a.ply");
  test::write_text(tmp / "b.ply", t.substr(0, t.size() - 5));
  EXPECT_THROW(read_ply(tmp / "b.ply"), InputError);
}

}  // namespace
}  // namespace stipple::tools
