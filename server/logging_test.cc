#include "server/logging.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <thread>

namespace socnav::server {
namespace {

TEST(RateLimiter, OneLinePerPeriodThenSaysHowManyWereHeld) {
  RateLimiter limiter(0.2);
  int printed = 0;
  for (int i = 0; i < 1000; ++i) printed += !limiter.Filter("disk", "disk is full").empty();
  EXPECT_EQ(printed, 1);
  EXPECT_NE(limiter.Filter("other", "another fault"), "");  // keys are independent
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  const std::string next = limiter.Filter("disk", "disk is full");
  EXPECT_NE(next.find("(999 more like it"), std::string::npos) << next;
}

TEST(RotatingLog, StaysUnderTwiceItsSize) {
  const auto dir = std::filesystem::temp_directory_path() / ("socnav_log_test_" + std::to_string(getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "requests.log").string();
  {
    RotatingLog log(path, 10000);
    for (int i = 0; i < 5000; ++i) log.Write("GET /v1/experiments 200 line " + std::to_string(i));
  }
  ASSERT_TRUE(std::filesystem::exists(path + ".1"));
  EXPECT_LE(std::filesystem::file_size(path), 10100u);
  EXPECT_LE(std::filesystem::file_size(path + ".1"), 10100u);
  EXPECT_FALSE(std::filesystem::exists(path + ".2"));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace socnav::server
