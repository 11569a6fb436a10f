#include "server/local_executor.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace socnav::server {
namespace {

namespace fs = std::filesystem;

// A worker started while the daemon has a file open (an artifact upload being written, a checkpoint being
// sent) must not hold that file: a replaced checkpoint's disk space would stay taken for as long as the
// worker (or the validator, as long as the daemon) lives. The launched program here lists the files its
// process holds into its work folder.
TEST(LocalExecutor, WorkersInheritNoOpenFilesOfTheDaemon) {
  const fs::path dir = fs::temp_directory_path() / ("socnav_executor_test_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string script = (dir / "list-fds.sh").string();
  {
    std::ofstream f(script);
    // argv: serve --server URL --job NAME --work DIR
    f << "#!/bin/sh\nfor f in /proc/$$/fd/*; do readlink \"$f\" || true; done > \"$7/fds\"\n";
  }
  ASSERT_EQ(chmod(script.c_str(), 0755), 0);
  // Opened as a plain stream would be: without close-on-exec.
  const std::string held = (dir / "upload-in-progress").string();
  const int fd = open(held.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 3);
  ASSERT_EQ(fcntl(fd, F_GETFD) & FD_CLOEXEC, 0);

  LocalExecutor executor(script, 1);
  LaunchRequest r;
  r.job_id = 1;
  r.job_name = "job-000001";
  r.lease = "lease";
  r.server_url = "http://127.0.0.1:1";
  r.work_dir = dir.string();
  r.log_path = (dir / "worker.log").string();
  int64_t pid = 0;
  ASSERT_TRUE(executor.Launch(r, &pid).ok());
  std::vector<ExitReport> exits;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (exits.empty() && std::chrono::steady_clock::now() < deadline) {
    exits = executor.Poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  close(fd);
  ASSERT_EQ(exits.size(), 1u);
  EXPECT_TRUE(exits[0].clean) << exits[0].how;
  std::ifstream in(dir / "fds");
  std::stringstream listing;
  listing << in.rdbuf();
  // The worker's own descriptors are there (its standard streams: /dev/null and its log)...
  EXPECT_NE(listing.str().find("worker.log"), std::string::npos) << listing.str();
  // ...and nothing else the daemon held.
  EXPECT_EQ(listing.str().find("upload-in-progress"), std::string::npos) << listing.str();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace socnav::server
