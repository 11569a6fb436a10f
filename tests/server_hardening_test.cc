// Hardening tests of socnavd: hostile or broken input against the real daemon on a loopback port. Each
// asserts that the daemon keeps answering, that the answer names the problem, and that nothing stored is
// lost or faked.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "server/spec.h"
#include "tests/daemon_harness.h"

namespace socnav::test {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

std::string DaemonPath() {
  const char* other = std::getenv("SOCNAV_TEST_SOCNAVD");
  return other ? other : SOCNAVD_PATH;
}

int Connect(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = htons(static_cast<uint16_t>(port));
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

// Reads until the peer closes or `timeout` passes; returns what arrived.
std::string ReadAll(int fd, std::chrono::milliseconds timeout, bool* closed = nullptr) {
  std::string out;
  const auto end = std::chrono::steady_clock::now() + timeout;
  if (closed) *closed = false;
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now()).count());
    if (poll(&p, 1, std::max(1, left)) <= 0) break;
    char buf[65536];
    const ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n <= 0) {
      if (closed) *closed = true;
      break;
    }
    out.append(buf, static_cast<size_t>(n));
    // One whole answer with a body of Content-Length bytes is enough.
    const size_t head = out.find("\r\n\r\n");
    if (head != std::string::npos) {
      const size_t cl = out.find("Content-Length: ");
      if (cl != std::string::npos && cl < head) {
        const size_t len = std::stoul(out.substr(cl + 16));
        if (out.size() >= head + 4 + len) break;
      }
    }
  }
  return out;
}

// Sends raw bytes as one request on a fresh connection; returns the raw answer ("" if none).
std::string Raw(int port, const std::string& request, std::chrono::milliseconds timeout = 10s) {
  const int fd = Connect(port);
  if (fd < 0) return "";
  send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  const std::string out = ReadAll(fd, timeout);
  close(fd);
  return out;
}

int StatusOf(const std::string& raw) {
  if (raw.rfind("HTTP/1.1 ", 0) != 0 || raw.size() < 12) return 0;
  return std::stoi(raw.substr(9, 3));
}

std::string BodyOf(const std::string& raw) {
  const size_t head = raw.find("\r\n\r\n");
  return head == std::string::npos ? "" : raw.substr(head + 4);
}

void ExpectAlive(Daemon& d) {
  auto r = d.Get("/healthz");
  ASSERT_TRUE(r) << "the daemon stopped answering: " << d.LogTail();
  EXPECT_EQ(r->status, 200);
}

std::string Submit(Daemon& d, const Json& spec, const httplib::Headers& h = {}) {
  auto r = d.Post("/v1/experiments", spec.dump(), h);
  if (!r) ADD_FAILURE() << "no answer to submit";
  if (!r) return "";
  EXPECT_EQ(r->status, 201) << r->body;
  return Json::parse(r->body).value("id", "");
}

// The attempt secret of a running local worker, read from its environment (as the worker itself has it).
std::string WorkerSecret(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/environ", std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string env = ss.str();
  const size_t at = env.find("SOCNAV_LEASE=");
  if (at == std::string::npos) return "";
  return env.substr(at + 13, env.find('\0', at) - at - 13);
}

// Waits until the experiment's first job runs in a local worker; returns (job id, worker pid).
std::pair<std::string, pid_t> RunningWorker(Daemon& d, const std::string& exp) {
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  const bool running = WaitFor([&] {
    j = d.GetJson("/v1/jobs/" + job);
    return j["state"] == "running" && j["worker_pid"].is_number() && j["message"] != "starting";
  }, 120s);
  if (!running) ADD_FAILURE() << "job never ran: " << j.dump() << d.LogTail();
  return {job, running ? j["worker_pid"].get<pid_t>() : -1};
}

TEST(ServerHardening, InvalidUtf8PathAndMalformedRequestsLeaveTheDaemonRunning) {
  Daemon d;
  d.Start();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(d.port()) + "\r\n";
  for (const char* path : {"/%FF", "/v1/experiments/%C0%AF", "/v1/jobs/%ED%A0%80/log", "/%FF%FE%FD"}) {
    const std::string answer = Raw(d.port(), std::string("GET ") + path + " HTTP/1.1\r\n" + host + "Connection: close\r\n\r\n");
    EXPECT_EQ(StatusOf(answer), 404) << path << ": " << answer;
    EXPECT_NO_THROW(Json::parse(BodyOf(answer))) << answer;
    ExpectAlive(d);
  }
  // Garbage request lines and headers.
  for (const std::string& junk : {std::string("\xff\xfe\r\n\r\n"), std::string("GET\r\n\r\n"),
                                  "POST /v1/experiments HTTP/1.1\r\n" + host + "Content-Length: 12abc\r\n\r\n{}",
                                  "POST /v1/experiments HTTP/1.1\r\n" + host + "Content-Length: -1\r\n\r\n"}) {
    Raw(d.port(), junk, 3s);
    ExpectAlive(d);
  }
}

TEST(ServerHardening, DeeplyNestedJsonIsRefusedWithoutCrashing) {
  Daemon d;
  d.Start();
  for (const char* open : {"[", "{\"a\":"}) {
    std::string body = "{\"name\": \"deep\", \"policies\": ";
    for (int i = 0; i < 100000; ++i) body += open;
    auto r = d.Post("/v1/experiments", body);
    ASSERT_TRUE(r) << "no answer: " << d.LogTail();
    EXPECT_EQ(r->status, 400) << r->body;
    EXPECT_NE(r->body.find("nested deeper"), std::string::npos) << r->body;
    ExpectAlive(d);
  }
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);
}

TEST(ServerHardening, BadValuesGet4xxNever5xx) {
  Daemon d;
  d.Start();
  const Json good = TinyExperiment("bad", 300, false);
  const std::string host = "Host: 127.0.0.1:" + std::to_string(d.port()) + "\r\n";
  auto post_raw = [&](const std::string& path, const std::string& body, const std::string& extra = "") {
    return Raw(d.port(), "POST " + path + " HTTP/1.1\r\n" + host + "Content-Type: application/json\r\n" + extra +
                             "Content-Length: " + std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body);
  };
  std::string huge = good.dump();
  huge.replace(huge.find("\"bad\""), 5, "1e400");
  EXPECT_EQ(StatusOf(post_raw("/v1/experiments", huge)), 400);
  std::string bad_utf8 = good.dump();
  bad_utf8.replace(bad_utf8.find("\"bad\""), 5, "\"b\xff\xfe" "d\"");
  EXPECT_EQ(StatusOf(post_raw("/v1/experiments", bad_utf8)), 400);
  EXPECT_EQ(StatusOf(post_raw("/v1/experiments", good.dump(), "Idempotency-Key: k\xff\xfe\r\n")), 400);
  // Query parameters are whole integers.
  const std::string exp = Submit(d, good);
  // Worker calls with a body of the wrong shape: 400 whatever the lease.
  EXPECT_EQ(StatusOf(post_raw("/v1/jobs/job-000001/heartbeat", R"({"progress": "x"})", "X-Socnav-Lease: nope\r\n")), 400);
  EXPECT_EQ(StatusOf(post_raw("/v1/jobs/job-000001/result", R"({"outcome": 5})", "X-Socnav-Lease: nope\r\n")), 400);
  EXPECT_EQ(StatusOf(post_raw("/v1/jobs/job-000001/log", R"([1, 2])", "X-Socnav-Lease: nope\r\n")), 400);
  EXPECT_EQ(d.Get("/v1/experiments?limit=5x")->status, 400);
  EXPECT_EQ(d.Get("/v1/experiments?limit=5")->status, 200);
  EXPECT_EQ(d.Get("/v1/experiments/" + exp + "/curves?points=500abc")->status, 400);
  EXPECT_EQ(d.Get("/v1/experiments/" + exp + "/curves?points=500")->status, 200);
  // A route that exists under another method is 405 with Allow.
  auto r = d.Get("/v1/experiments/" + exp + "/cancel");
  EXPECT_EQ(r->status, 405);
  EXPECT_EQ(r->get_header_value("Allow"), "POST");
  EXPECT_EQ(d.Delete("/v1/jobs/job-000001")->status, 405);
  EXPECT_EQ(d.Get("/v1/no-such-thing")->status, 404);
  auto metrics = d.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->body.find("socnav_http_responses_total{code=\"5"), std::string::npos) << metrics->body;
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 1u);
}

TEST(ServerHardening, ChunkedBodyOverTheCapIsCutOffEarly) {
  Daemon d({"--max-body", "65536"});
  d.Start();
  const int fd = Connect(d.port());
  ASSERT_GE(fd, 0);
  const std::string head = "POST /v1/experiments HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(d.port()) +
                           "\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n";
  send(fd, head.data(), head.size(), MSG_NOSIGNAL);
  const std::string chunk_data(60000, ' ');
  char size_line[32];
  std::snprintf(size_line, sizeof size_line, "%zx\r\n", chunk_data.size());
  const std::string chunk = size_line + chunk_data + "\r\n";
  size_t sent = 0;
  // Up to 300 MB, unless the daemon stops reading first.
  while (sent < 300u << 20) {
    const ssize_t n = send(fd, chunk.data(), chunk.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      pollfd p{fd, POLLOUT, 0};
      if (poll(&p, 1, 3000) <= 0) break;  // the daemon stopped reading
      continue;
    }
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
  }
  const std::string answer = ReadAll(fd, 5s);
  close(fd);
  EXPECT_EQ(StatusOf(answer), 413) << answer.substr(0, 300);
  EXPECT_LT(sent, 16u << 20) << "the daemon read " << sent << " bytes of a body capped at 64 KiB";
  ExpectAlive(d);
}

TEST(ServerHardening, BrowserRequestsFromOtherSitesAreRefused) {
  Daemon d;
  d.Start();
  const std::string spec = TinyExperiment("csrf", 300, false).dump();
  const std::string own = "127.0.0.1:" + std::to_string(d.port());
  struct Case {
    std::string what;
    httplib::Headers headers;
    std::string content_type;
    int status;
  };
  for (const Case& c : std::vector<Case>{
           {"text/plain", {}, "text/plain", 415},
           {"form", {}, "application/x-www-form-urlencoded", 415},
           {"foreign Origin", {{"Origin", "http://evil.example"}}, "application/json", 403},
           {"foreign Host (DNS rebinding)", {{"Host", "evil.example:" + std::to_string(d.port())}}, "application/json", 403},
           {"text/plain + foreign Origin", {{"Origin", "http://evil.example"}}, "text/plain", 415}}) {
    httplib::Client cli(d.url());
    cli.set_read_timeout(60);
    auto r = cli.Post("/v1/experiments", c.headers, spec, c.content_type.c_str());
    ASSERT_TRUE(r) << c.what;
    EXPECT_EQ(r->status, c.status) << c.what << ": " << r->body;
  }
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);
  // The daemon's own page (same Origin) and curl (no Origin) may.
  httplib::Client cli(d.url());
  cli.set_read_timeout(60);
  auto same = cli.Post("/v1/experiments", {{"Origin", "http://" + own}}, spec, "application/json");
  ASSERT_TRUE(same);
  EXPECT_EQ(same->status, 201) << same->body;
  const std::string exp = Json::parse(same->body)["id"];
  // A cancel from a foreign page (no body, so no content type to refuse) is stopped by its Origin.
  auto cancel = cli.Post("/v1/experiments/" + exp + "/cancel", {{"Origin", "http://evil.example"}}, "", "");
  ASSERT_TRUE(cancel);
  EXPECT_EQ(cancel->status, 403);
  EXPECT_NE(d.GetJson("/v1/experiments/" + exp)["status"], "cancelled");
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
}

TEST(ServerHardening, NonLoopbackListenWithoutTokenIsRefused) {
  const std::string data = MakeTempDir("listen");
  const std::string out = data + "/out.txt";
  const std::string cmd = "timeout 20 " + DaemonPath() + " --listen 0.0.0.0:0 --data " + data + "/d --quiet > " + out + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream f(out);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(WEXITSTATUS(rc), 2) << ss.str();
  EXPECT_NE(ss.str().find("--allow-insecure-listen"), std::string::npos) << ss.str();
  fs::remove_all(data);
}

TEST(ServerHardening, SecondDaemonOnTheSameDataFolderRefusesAndLeavesTheFirstsWorkers) {
  Daemon d({"--kill-grace", "2"});
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("lock", 1000000, false, 0));
  const auto [job, pid] = RunningWorker(d, exp);
  ASSERT_GT(pid, 0);
  const std::string out = d.data_dir() + "/second.txt";
  const std::string cmd = "timeout 20 " + DaemonPath() + " --listen 127.0.0.1:" + std::to_string(FreeLoopbackPort()) +
                          " --data " + d.data_dir() + "/data --worker " + WORKER_PATH + " --quiet > " + out + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream f(out);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_NE(WEXITSTATUS(rc), 0);
  EXPECT_NE(ss.str().find("in use by another socnavd (pid " + std::to_string(d.pid()) + ")"), std::string::npos)
      << ss.str();
  std::this_thread::sleep_for(500ms);
  EXPECT_TRUE(Alive(pid)) << "the second daemon stopped the first one's worker";
  EXPECT_EQ(d.GetJson("/v1/jobs/" + job)["state"], "running");
  EXPECT_EQ(d.GetJson("/v1/jobs/" + job)["attempts"], 1);
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
  d.WaitExperiment(exp, {"cancelled"}, 60s);
}

TEST(ServerHardening, WorkerCallsNeedTheAttemptSecretNotTheUserToken) {
  Daemon d({"--token", "s3cret", "--kill-grace", "2"});
  d.Start();
  const httplib::Headers user = {{"Authorization", "Bearer s3cret"}};
  const std::string exp = Submit(d, TinyExperiment("impostor", 1000000, false, 0), user);
  const auto [job, pid] = RunningWorker(d, exp);
  ASSERT_GT(pid, 0);
  // The user token is not visible in the daemon's command line either (it came as --token).
  std::ifstream cmdline("/proc/" + std::to_string(d.pid()) + "/cmdline", std::ios::binary);
  std::stringstream cl;
  cl << cmdline.rdbuf();
  EXPECT_EQ(cl.str().find("s3cret"), std::string::npos);
  // A user with the token claims, uploads and reports: all refused.
  httplib::Client cli(d.url());
  cli.set_read_timeout(60);
  EXPECT_EQ(cli.Post("/v1/jobs/" + job + "/claim", user, "{}", "application/json")->status, 401);
  EXPECT_EQ(cli.Put("/v1/jobs/" + job + "/artifacts/policy.json", user, "{}", "application/json")->status, 401);
  EXPECT_EQ(cli.Post("/v1/jobs/" + job + "/result", user, R"({"outcome": "succeeded"})", "application/json")->status, 401);
  httplib::Headers guess = user;
  guess.emplace("X-Socnav-Lease", "0123456789abcdef0123456789abcdef");
  EXPECT_EQ(cli.Post("/v1/jobs/" + job + "/claim", guess, "{}", "application/json")->status, 409);
  EXPECT_EQ(cli.Post("/v1/jobs/" + job + "/result", guess, R"({"outcome": "succeeded"})", "application/json")->status, 409);
  EXPECT_EQ(cli.Put("/v1/jobs/" + job + "/artifacts/policy.json", guess, "{}", "application/json")->status, 409);
  const Json j = d.GetJson("/v1/jobs/" + job);
  EXPECT_EQ(j["state"], "running");
  EXPECT_TRUE(j["artifacts"].empty()) << j["artifacts"].dump();
  EXPECT_EQ(d.GetJson("/v1/experiments/" + exp)["status"], "running");
  // The worker's own secret works without the user token; its metrics must be in range.
  const std::string secret = WorkerSecret(pid);
  ASSERT_EQ(secret.size(), 32u);
  const httplib::Headers worker = {{"X-Socnav-Lease", secret}};
  auto hb = cli.Post("/v1/jobs/" + job + "/heartbeat", worker, R"({"progress": 0.1})", "application/json");
  EXPECT_EQ(hb->status, 200) << hb->body;
  auto m = cli.Post("/v1/jobs/" + job + "/metrics", worker, R"({"points": [{"series": "x", "step": 1e30, "value": 1}]})",
                    "application/json");
  EXPECT_EQ(m->status, 400) << m->body;
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "", user)->status, 202);
  const Json done = d.WaitExperiment(exp, {"cancelled", "failed", "succeeded"}, 60s);
  EXPECT_EQ(done["status"], "cancelled");
}

TEST(ServerHardening, BodylessCancelAndCancelAfterSuccess) {
  Daemon d;
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("cancel-late", 300, false));
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << d.LogTail();
  // What `curl -X POST URL` sends: no body, no Content-Length.
  const auto t0 = std::chrono::steady_clock::now();
  const std::string answer = Raw(d.port(), "POST /v1/experiments/" + exp + "/cancel HTTP/1.1\r\nHost: 127.0.0.1:" +
                                               std::to_string(d.port()) + "\r\nAccept: */*\r\n\r\n");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s) << "the daemon waited for a body that never comes";
  EXPECT_EQ(StatusOf(answer), 409) << answer;
  const Json after = d.GetJson("/v1/experiments/" + exp);
  EXPECT_EQ(after["status"], "succeeded");
  EXPECT_EQ(after["jobs"][0]["state"], "succeeded");
  // A body-less cancel of a live experiment is accepted.
  const std::string live = Submit(d, TinyExperiment("cancel-live", 1000000, false, 0));
  const std::string ok = Raw(d.port(), "POST /v1/experiments/" + live + "/cancel HTTP/1.1\r\nHost: 127.0.0.1:" +
                                           std::to_string(d.port()) + "\r\n\r\n");
  EXPECT_EQ(StatusOf(ok), 202) << ok;
  EXPECT_EQ(d.WaitExperiment(live, {"cancelled"}, 60s)["status"], "cancelled");
  // A deleted artifact file is an error, never a 200 with missing bytes.
  const std::string train = done["jobs"][0]["id"];
  fs::remove_all(d.data_dir() + "/data/artifacts/" + train);
  auto art = d.Get("/v1/jobs/" + train + "/artifacts/policy.json");
  ASSERT_TRUE(art);
  EXPECT_EQ(art->status, 410) << art->body;
  ExpectAlive(d);
}

TEST(ServerHardening, AnUploadCutOffMidwayStoresNothingAndKeepsTheLastWholeVersion) {
  Daemon d({"--kill-grace", "2"});
  // What a previous daemon was receiving when it ended is thrown away at start-up.
  fs::create_directories(d.data_dir() + "/data/uploads");
  std::ofstream(d.data_dir() + "/data/uploads/job-000009-0123-1") << "half an upload";
  d.Start();
  EXPECT_FALSE(fs::exists(d.data_dir() + "/data/uploads/job-000009-0123-1")) << "a stale upload survived start-up";
  const std::string exp = Submit(d, TinyExperiment("cut-upload", 1000000, false, 0));
  const auto [job, pid] = RunningWorker(d, exp);
  ASSERT_GT(pid, 0);
  const std::string secret = WorkerSecret(pid);
  ASSERT_EQ(secret.size(), 32u);
  httplib::Client cli(d.url());
  const httplib::Headers worker = {{"X-Socnav-Lease", secret}};
  auto first = cli.Put("/v1/jobs/" + job + "/artifacts/cut.bin", worker, "the whole first version", "application/octet-stream");
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 201) << first->body;
  // A second version announced as 100 MB (over the bytes the poller gathers before a request thread takes
  // it), of which 64 KiB arrive before the connection is closed.
  const int fd = Connect(d.port());
  ASSERT_GE(fd, 0);
  const std::string head = "PUT /v1/jobs/" + job + "/artifacts/cut.bin HTTP/1.1\r\nHost: 127.0.0.1:" +
                           std::to_string(d.port()) + "\r\nX-Socnav-Lease: " + secret +
                           "\r\nContent-Type: application/octet-stream\r\nContent-Length: 100000000\r\n\r\n" +
                           std::string(65536, 'x');
  send(fd, head.data(), head.size(), MSG_NOSIGNAL);
  std::this_thread::sleep_for(300ms);
  close(fd);
  const std::string uploads = d.data_dir() + "/data/uploads";
  const bool swept = WaitFor([&] {
    std::error_code ec;
    return fs::is_empty(uploads, ec) || !fs::exists(uploads);
  }, 10s);
  EXPECT_TRUE(swept) << "a cut-off upload's bytes stayed in " << uploads;
  auto art = cli.Get("/v1/jobs/" + job + "/artifacts/cut.bin");
  ASSERT_TRUE(art);
  EXPECT_EQ(art->status, 200);
  EXPECT_EQ(art->body, "the whole first version") << "a truncated upload replaced the stored artifact";
  const Json with_cut = d.GetJson("/v1/jobs/" + job);  // kept: the loop reads into it
  bool listed = false;
  for (const Json& a : with_cut["artifacts"]) {
    if (a["name"] != "cut.bin") continue;
    listed = true;
    EXPECT_EQ(a["bytes"], 23) << a.dump();
  }
  EXPECT_TRUE(listed) << with_cut["artifacts"].dump();
  for (const auto& entry : fs::recursive_directory_iterator(d.data_dir() + "/data/artifacts/" + job)) {
    EXPECT_EQ(entry.path().filename().string().find("part"), std::string::npos) << entry.path();
  }
  ExpectAlive(d);
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
  d.WaitExperiment(exp, {"cancelled"}, 60s);
}

TEST(ServerHardening, OversizedJobsAreRefusedAtSubmit) {
  Daemon d;
  d.Start();
  for (long buffer : {20'000'000L, 100'000'000L}) {
    Json spec = TinyExperiment("huge", 300, false);
    spec["policies"][0]["train"]["sac"]["buffer_size"] = buffer;
    auto r = d.Post("/v1/experiments", spec.dump());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 422) << r->body;
    EXPECT_NE(r->body.find("policies[0].train.sac.buffer_size"), std::string::npos) << r->body;
    EXPECT_NE(r->body.find("GiB"), std::string::npos) << r->body;
  }
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);
}

TEST(ServerHardening, TrainingsWhoseCheckpointWouldExceedTheArtifactLimitAreRefusedAtSubmit) {
  // Checkpoints kept after success: the test reads the one the worker uploaded.
  Daemon d({"--max-artifact", "2000000", "--checkpoint-retention", "-1"});
  d.Start();
  const Json fits = TinyExperiment("fits", 400, false, 100);
  const std::string exp = Submit(d, fits);
  // 30,000 transitions of 144-value observations: about 35 MB of replay buffer in the checkpoint.
  Json big = TinyExperiment("big", 30000, false);
  big["policies"][0]["train"]["sac"]["buffer_size"] = 30000;
  auto r = d.Post("/v1/experiments", big.dump());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 422) << r->body;
  EXPECT_NE(r->body.find("policies[0].train.sac.buffer_size"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("checkpoint"), std::string::npos) << r->body;
  EXPECT_NE(r->body.find("--max-artifact"), std::string::npos) << r->body;
  // The same buffer in a training too short to fill it fits: the checkpoint holds the filled part only.
  big["policies"][0]["train"]["env_steps"] = 400;
  big["name"] = "short";
  const std::string short_exp = Submit(d, big);
  for (const std::string& id : {exp, short_exp}) {
    ASSERT_EQ(d.WaitExperiment(id, {"succeeded", "failed", "cancelled"}, 180s)["status"], "succeeded") << d.LogTail();
  }
  // The estimate the daemon refused by is one from above of the checkpoint the worker uploaded, and not far.
  const Json job = d.GetJson("/v1/jobs/" + d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"].get<std::string>());
  const double estimate = server::EstimateCheckpointBytes(fits["policies"][0]["train"]);
  bool found = false;
  for (const Json& a : job["artifacts"]) {
    if (a["name"] != "checkpoint") continue;
    found = true;
    EXPECT_LE(a["bytes"].get<double>(), estimate) << a.dump();
    EXPECT_GE(a["bytes"].get<double>(), estimate / 4) << a.dump();
  }
  EXPECT_TRUE(found) << job["artifacts"].dump();
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 2u);
}

TEST(ServerHardening, SlowClientsNeitherFreezeTheApiNorCostRunningJobsTheirAttempts) {
  Daemon d({"--header-timeout", "2", "--lease-timeout", "4"});
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("slow", 1000000, false, 0));
  const auto [job, pid] = RunningWorker(d, exp);
  ASSERT_GT(pid, 0);
  // 16 clients sending a header byte every 300 ms (twice the request threads), for 8 s.
  std::atomic<bool> stop{false};
  std::atomic<int> cut_off{0};
  std::vector<std::thread> slow;
  for (int i = 0; i < 16; ++i) {
    slow.emplace_back([&] {
      while (!stop) {
        const int fd = Connect(d.port());
        if (fd < 0) return;
        const std::string req = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ";
        bool closed = false;
        for (size_t k = 0; !stop && !closed; ++k) {
          if (send(fd, &req[k % req.size()], 1, MSG_NOSIGNAL) != 1) closed = true;
          pollfd p{fd, POLLIN, 0};
          if (poll(&p, 1, 300) > 0) closed = true;  // an answer (408) or a close
        }
        if (closed) ++cut_off;
        close(fd);
      }
    });
  }
  std::this_thread::sleep_for(500ms);
  int answered = 0, slowest_ms = 0;
  const auto end = std::chrono::steady_clock::now() + 8s;
  while (std::chrono::steady_clock::now() < end) {
    httplib::Client c(d.url());
    c.set_connection_timeout(5);
    c.set_read_timeout(5);
    const auto t0 = std::chrono::steady_clock::now();
    auto r = c.Get("/v1/jobs/" + job);
    const int ms = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t0).count());
    slowest_ms = std::max(slowest_ms, ms);
    if (r && r->status == 200) ++answered;
    std::this_thread::sleep_for(200ms);
  }
  stop = true;
  for (auto& t : slow) t.join();
  EXPECT_GE(answered, 10) << "the API froze under slow clients";
  EXPECT_LE(slowest_ms, 3500) << "a read waited behind slow clients";
  EXPECT_GE(cut_off.load(), 16) << "slow clients were never cut off";
  // The worker's heartbeats went through: its attempt was never lost.
  const Json j = d.GetJson("/v1/jobs/" + job);
  EXPECT_EQ(j["state"], "running") << j.dump();
  EXPECT_EQ(j["attempts"], 1) << d.LogTail();
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
  d.WaitExperiment(exp, {"cancelled"}, 60s);
}

// Many more connections than request threads: idle ones, ones that trickle their headers, keep-alive ones
// between requests, and pipelined requests. None holds a thread, so a normal client is answered at once.
TEST(ServerHardening, HundredsOfIdleAndSlowConnectionsHoldNoRequestThread) {
  Daemon d({"--http-threads", "4", "--header-timeout", "3", "--max-connections", "1000"});
  d.Start();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(d.port()) + "\r\n";
  // 200 connections that send nothing, 100 that send a header byte every 250 ms, 50 keep-alive connections
  // left open after one answered request.
  std::vector<int> idle, slow, kept;
  for (int i = 0; i < 200; ++i) idle.push_back(Connect(d.port()));
  for (int i = 0; i < 100; ++i) slow.push_back(Connect(d.port()));
  for (int i = 0; i < 50; ++i) {
    const int fd = Connect(d.port());
    const std::string req = "GET /healthz HTTP/1.1\r\n" + host + "\r\n";
    send(fd, req.data(), req.size(), MSG_NOSIGNAL);
    EXPECT_EQ(StatusOf(ReadAll(fd, 5s)), 200);
    kept.push_back(fd);
  }
  for (int fd : idle) ASSERT_GE(fd, 0);
  for (int fd : slow) ASSERT_GE(fd, 0);
  std::atomic<bool> stop{false};
  std::thread trickle([&] {
    const std::string req = "GET /healthz HTTP/1.1\r\n" + host + "X-Slow: ";
    for (size_t k = 0; !stop; ++k) {
      for (int fd : slow) send(fd, &req[k % req.size()], 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(250ms);
    }
  });
  // For 2.5 s (inside the header timeout, so every slow and idle connection is still open): a fresh client's
  // request and a pipelined pair on one connection are answered quickly.
  int answered = 0, slowest_ms = 0;
  const auto end = std::chrono::steady_clock::now() + 2500ms;
  while (std::chrono::steady_clock::now() < end) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string two = "GET /healthz HTTP/1.1\r\n" + host + "\r\nGET /v1/experiments HTTP/1.1\r\n" + host +
                            "Connection: close\r\n\r\n";
    const int fd = Connect(d.port());
    ASSERT_GE(fd, 0);
    send(fd, two.data(), two.size(), MSG_NOSIGNAL);
    bool closed = false;
    std::string both;
    while (!closed && std::chrono::steady_clock::now() - t0 < 5s) both += ReadAll(fd, 5s, &closed);
    close(fd);
    const int ms = static_cast<int>(
        std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t0).count());
    slowest_ms = std::max(slowest_ms, ms);
    size_t answers = 0;
    for (size_t at = both.find("HTTP/1.1 200"); at != std::string::npos; at = both.find("HTTP/1.1 200", at + 1)) ++answers;
    EXPECT_EQ(answers, 2u) << both;
    ++answered;
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_GE(answered, 10);
  EXPECT_LE(slowest_ms, 1000) << "a request waited behind idle or slow connections";
  // The trickling connections are answered 408 and closed at the header timeout; idle ones are closed.
  std::this_thread::sleep_for(1500ms);
  int timed_out = 0, idle_closed = 0;
  for (int fd : slow) {
    bool closed = false;
    const std::string answer = ReadAll(fd, 2s, &closed);
    if (StatusOf(answer) == 408) ++timed_out;
  }
  stop = true;
  trickle.join();
  for (int fd : idle) {
    bool closed = false;
    ReadAll(fd, 2s, &closed);
    if (closed) ++idle_closed;
  }
  EXPECT_EQ(timed_out, 100);
  EXPECT_EQ(idle_closed, 200);
  for (int fd : slow) close(fd);
  for (int fd : idle) close(fd);
  for (int fd : kept) close(fd);
  ExpectAlive(d);
}

// Connections over --max-connections are answered 503 at once and closed; the daemon goes on serving.
TEST(ServerHardening, ConnectionsOverTheCapAreAnswered503) {
  Daemon d({"--max-connections", "40"});
  d.Start();
  // Each held connection is answered once and kept alive, so the daemon has taken all 40 before the next
  // (a bare connect may still wait in the accept queue on a loaded machine).
  std::vector<int> held;
  for (int i = 0; i < 40; ++i) {
    const int fd = Connect(d.port());
    ASSERT_GE(fd, 0);
    const std::string get = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
    ASSERT_EQ(send(fd, get.data(), get.size(), MSG_NOSIGNAL), static_cast<ssize_t>(get.size()));
    ASSERT_EQ(StatusOf(ReadAll(fd, 5s)), 200) << "held connection " << i;
    held.push_back(fd);
  }
  const int extra = Connect(d.port());
  ASSERT_GE(extra, 0);
  bool closed = false;
  const std::string answer = ReadAll(extra, 5s, &closed);
  EXPECT_EQ(StatusOf(answer), 503) << answer;
  if (!closed) ReadAll(extra, 5s, &closed);
  EXPECT_TRUE(closed) << "the connection over the cap was left open";
  close(extra);
  for (int fd : held) close(fd);
  EXPECT_TRUE(WaitFor([&] {
    auto r = d.Get("/healthz");
    return r && r->status == 200;
  }, 5s));
}

}  // namespace
}  // namespace socnav::test
