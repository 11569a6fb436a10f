#include "core/base/json_util.h"

#include <gtest/gtest.h>

namespace socnav::json_util {
namespace {

struct Params {
  double gain = 2.0;
  int samples = 8;
};

Status Read(const Json& j, Params* p) {
  return ReadNumberFields(j, "params", {{"gain", &p->gain}, {"samples", nullptr, &p->samples, 1, 100}});
}

TEST(ReadNumberFields, NullKeepsTheDefaultsAndGivenFieldsAreRead) {
  Params p;
  ASSERT_TRUE(Read(Json(), &p).ok());
  EXPECT_EQ(p.gain, 2.0);
  EXPECT_EQ(p.samples, 8);
  ASSERT_TRUE(Read(Json::parse(R"({"gain": 0.5, "samples": 12})"), &p).ok());
  EXPECT_EQ(p.gain, 0.5);
  EXPECT_EQ(p.samples, 12);
}

TEST(ReadNumberFields, ErrorsNameTheField) {
  Params p;
  for (const char* bad : {R"({"gian": 1})", R"({"gain": "fast"})", R"({"samples": 0})", R"({"samples": 2.5})",
                          R"([1, 2])"}) {
    const Status s = Read(Json::parse(bad), &p);
    ASSERT_FALSE(s.ok()) << bad;
    EXPECT_NE(s.message().find("params"), std::string::npos) << s.message();
  }
  EXPECT_NE(Read(Json::parse(R"({"gian": 1})"), &p).message().find("gian"), std::string::npos);
  EXPECT_NE(Read(Json::parse(R"({"samples": 0})"), &p).message().find("samples"), std::string::npos);
  EXPECT_EQ(p.samples, 8);  // a failed read leaves what it did not read
}

}  // namespace
}  // namespace socnav::json_util
