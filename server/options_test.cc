#include "server/options.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <vector>

namespace socnav::server {
namespace {

Status Parse(std::vector<std::string> args, ServerOptions* o) {
  args.insert(args.begin(), "socnavd");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  if (Status s = o->MergeArgs(static_cast<int>(argv.size()), argv.data()); !s.ok()) return s;
  return o->Validate();
}

TEST(ServerOptions, NumbersMustBeWholeAndInRange) {
  for (const auto& bad : std::vector<std::vector<std::string>>{{"--max-body", "-5"},
                                                               {"--max-body", "5x"},
                                                               {"--max-body", "1e12"},
                                                               {"--http-threads", "8.5"},
                                                               {"--max-parallel", "-1"},
                                                               {"--lease-timeout", "nan"},
                                                               {"--max-failures", "0"},
                                                               {"--max-artifact", "1000"},
                                                               {"--max-artifact", "2e12"}}) {
    ServerOptions o;
    const Status s = Parse(bad, &o);
    EXPECT_FALSE(s.ok()) << bad[0] << " " << bad[1];
    EXPECT_NE(s.message().find(bad[0].substr(2)), std::string::npos) << s.message();
  }
  ServerOptions o;
  ASSERT_TRUE(Parse({"--max-body", "4096", "--http-threads", "16", "--max-artifact", "8000000000"}, &o).ok());
  EXPECT_EQ(o.max_body_bytes, 4096u);
  EXPECT_EQ(o.max_artifact_bytes, 8000000000u);
  EXPECT_EQ(o.http_threads, 16);
}

TEST(ServerOptions, NonLoopbackListenNeedsATokenOrAnExplicitOverride) {
  ServerOptions open;
  const Status s = Parse({"--listen", "0.0.0.0:8080"}, &open);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("--allow-insecure-listen"), std::string::npos) << s.message();
  ServerOptions with_token;
  EXPECT_TRUE(Parse({"--listen", "0.0.0.0:8080", "--token", "t"}, &with_token).ok());
  ServerOptions forced;
  EXPECT_TRUE(Parse({"--listen", "0.0.0.0:8080", "--allow-insecure-listen"}, &forced).ok());
  ServerOptions loopback;
  EXPECT_TRUE(Parse({"--listen", "127.0.0.1:8080"}, &loopback).ok());
}

TEST(ServerOptions, TokenFromAFile) {
  const std::string path = testing::TempDir() + "/socnav_token_" + std::to_string(getpid());
  std::ofstream(path) << "s3cret-from-file\n";
  ServerOptions o;
  ASSERT_TRUE(Parse({"--token-file", path}, &o).ok());
  EXPECT_EQ(o.token, "s3cret-from-file");
  std::ofstream(path) << "\n";
  ServerOptions empty;
  EXPECT_FALSE(Parse({"--token-file", path}, &empty).ok());
  std::remove(path.c_str());
  ServerOptions missing;
  EXPECT_FALSE(Parse({"--token-file", path}, &missing).ok());
}

}  // namespace
}  // namespace socnav::server
