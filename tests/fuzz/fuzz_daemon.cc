// fuzz_daemon: a seeded mutation fuzzer for socnavd's spec validation and HTTP request path.
//
//   build/tests/fuzz_daemon [--seconds S] [--execs N] [--seed N] [--corpus DIR]... [--out DIR]
//                           [--only spec|submit|raw] [--json]
//
// Seeds are the *.json files of the corpus folders (default: configs/, configs/paper/, configs/learner/ and
// tests/fuzz/corpus/, which holds hand-made bad specs). Each execution picks a seed and applies 1 to 4
// mutations, either on the bytes (bit flips, truncation, deletion, duplication, invalid UTF-8, huge or odd
// numbers, deep nesting) or on the parsed document (a value replaced by one of another type, a key removed or
// added, an array emptied or repeated). Three targets share the time:
//   - spec: in-process, the daemon's own parsing rules (nesting depth, nlohmann::json) and ValidateExperiment,
//     then Expand and EstimateTrainMemory when it accepts;
//   - submit: the mutated spec POSTed to a real socnavd (own data folder, --max-parallel 0 so that accepted
//     experiments stay queued and no worker trains; specs are still checked by its socnav-worker validator);
//   - raw: mutated HTTP requests on a raw socket to the other routes (request line, query values, headers,
//     bodies of the worker routes with forged attempt secrets, cancel, delete).
// Failures: the daemon process ending (a crash), any 5xx answer, no answer within 60 s to a submit (valid
// specs wait for the socnav-worker validator, seconds on a loaded machine) or 30 s to another request (a
// hang), or the in-process target throwing. Each failing input is written to --out and the program exits 1; a crash of the
// in-process target kills this program, after the input was written to --out/current.
// The run is deterministic for a given --seed and --execs (the time budget only cuts it short).
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <arpa/inet.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

#include "server/api.h"
#include "server/spec.h"
#include "tests/daemon_harness.h"

namespace fs = std::filesystem;
using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

// splitmix64: a small generator whose sequence is the same on every platform and standard library.
class Rng {
 public:
  explicit Rng(uint64_t seed) : s_(seed) {}
  uint64_t Next() {
    uint64_t z = (s_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  size_t Below(size_t n) { return n == 0 ? 0 : static_cast<size_t>(Next() % n); }
  bool Chance(int percent) { return Below(100) < static_cast<size_t>(percent); }

 private:
  uint64_t s_;
};

// Values that have broken JSON services before: numbers outside every integer and double range, negative
// zero, NaN spellings, invalid UTF-8 (lone continuation bytes, overlong forms, surrogates, truncated
// sequences), escapes of lone surrogates, control characters and empty containers.
const std::vector<std::string> kTokens = {
    "1e400", "-1e400", "1e-400", "-0", "0.0", "9223372036854775807", "9223372036854775808", "-9223372036854775809",
    "18446744073709551616", "4294967296", "2147483648", "-1", "1.5", "NaN", "Infinity", "null", "true", "false",
    "[]", "{}", "\"\"", "\"\\ud800\"", "\"\\udfff\\ud800\"", "\"\\u0000\"", "\xff", "\xc0\x80", "\xed\xa0\x80",
    "\xe2\x82", "\xf4\x90\x80\x80", "\x80", "\x00", "\r\n", "\"", "\\", ",", ":", "[", "{", "]", "}",
    "1111111111111111111111111111111111111111111111111", "0x10", "01", "1e", "-", ".5", "\"WALLS-A\"",
    "\"T1\"", "\"ros-nav\"", "\"t1\"", "1e9", "100000000000", "\"../../etc/passwd\"", "\"%FF\""};

const std::vector<std::string> kKeys = {"name", "policies", "train", "evaluate", "layouts", "pedestrians", "seeds",
                                        "env_steps", "sac", "buffer_size", "batch_size", "hidden", "runs",
                                        "episodes", "record", "model", "baseline", "env", "set", "num_envs",
                                        "checkpoint_every", "eval_every", "description", "unknown_key", ""};

std::string RandomJsonValue(Rng& rng, int depth) {
  switch (rng.Below(depth > 3 ? 6 : 8)) {
    case 0: return kTokens[rng.Below(kTokens.size())];
    case 1: return std::to_string(static_cast<int64_t>(rng.Next()));
    case 2: return "\"" + std::string(rng.Below(4) == 0 ? 100000 : rng.Below(40), 'x') + "\"";
    case 3: return rng.Chance(50) ? "true" : "null";
    case 4: return std::to_string(static_cast<double>(rng.Next()) * (rng.Chance(50) ? 1e-300 : 1e280));
    case 5: return "\"" + kKeys[rng.Below(kKeys.size())] + "\"";
    case 6: {
      std::string s = "[";
      const size_t n = rng.Below(4);
      for (size_t i = 0; i < n; ++i) s += (i ? "," : "") + RandomJsonValue(rng, depth + 1);
      return s + "]";
    }
    default: {
      std::string s = "{";
      const size_t n = rng.Below(3);
      for (size_t i = 0; i < n; ++i) {
        s += (i ? ",\"" : "\"") + kKeys[rng.Below(kKeys.size())] + "\":" + RandomJsonValue(rng, depth + 1);
      }
      return s + "}";
    }
  }
}

// Tree mutations: a parsed document with one node replaced, removed, added to or repeated.
void MutateTree(Json& doc, Rng& rng) {
  // Walk to a random node.
  Json* node = &doc;
  for (int steps = static_cast<int>(rng.Below(6)); steps > 0; --steps) {
    if (node->is_object() && !node->empty()) {
      auto it = node->begin();
      std::advance(it, rng.Below(node->size()));
      node = &it.value();
    } else if (node->is_array() && !node->empty()) {
      node = &(*node)[rng.Below(node->size())];
    } else {
      break;
    }
  }
  switch (rng.Below(6)) {
    case 0: {  // replace by a value of some other type
      Json v;
      try {
        v = Json::parse(RandomJsonValue(rng, 0));
      } catch (const Json::exception&) {
        v = "\xef\xbf\xbd";
      }
      *node = std::move(v);
      break;
    }
    case 1:  // remove a key or element
      if (node->is_object() && !node->empty()) {
        auto it = node->begin();
        std::advance(it, rng.Below(node->size()));
        node->erase(it);
      } else if (node->is_array() && !node->empty()) {
        node->erase(node->begin() + static_cast<long>(rng.Below(node->size())));
      }
      break;
    case 2:  // add a key (often a known one in the wrong place)
      if (node->is_object()) {
        try {
          (*node)[kKeys[rng.Below(kKeys.size())]] = Json::parse(RandomJsonValue(rng, 0));
        } catch (const Json::exception&) {
          (*node)["unknown_key"] = 1;
        }
      }
      break;
    case 3:  // repeat an array's elements (many seeds, many policies, duplicate names)
      if (node->is_array() && !node->empty()) {
        const Json first = (*node)[0];
        for (size_t i = 0, n = 1 + rng.Below(rng.Chance(10) ? 200 : 5); i < n; ++i) node->push_back(first);
      }
      break;
    case 4:  // a number at an extreme
      if (node->is_number()) {
        const double extremes[] = {0, -1, 1e18, -1e18, 1e308, 4294967296.0, 2147483647.0, 0.5, 1e-9, 9.2e18};
        *node = extremes[rng.Below(10)];
      } else if (node->is_string()) {
        *node = node->get<std::string>() + std::string(rng.Below(3000), 'A');
      }
      break;
    default:  // wrap in an array
      *node = Json::array({*node});
      break;
  }
}

// Byte mutations of a text.
void MutateBytes(std::string& s, Rng& rng) {
  if (s.empty()) s = "{}";
  const size_t at = rng.Below(s.size() + 1);
  switch (rng.Below(9)) {
    case 0:  // flip a bit
      if (at < s.size()) s[at] = static_cast<char>(s[at] ^ (1 << rng.Below(8)));
      break;
    case 1:  // truncate
      s.resize(at);
      break;
    case 2: {  // delete a range
      const size_t n = std::min(s.size() - std::min(at, s.size()), rng.Below(32) + 1);
      if (at < s.size()) s.erase(at, n);
      break;
    }
    case 3: {  // duplicate a range
      if (at < s.size()) {
        const std::string piece = s.substr(at, rng.Below(64) + 1);
        s.insert(std::min(s.size(), at + rng.Below(64)), piece);
      }
      break;
    }
    case 4:  // insert a token
      s.insert(at, kTokens[rng.Below(kTokens.size())]);
      break;
    case 5: {  // replace a number by a token
      size_t p = s.find_first_of("0123456789", at);
      if (p == std::string::npos) p = s.find_first_of("0123456789");
      if (p != std::string::npos) {
        size_t e = s.find_first_not_of("0123456789.eE+-", p);
        if (e == std::string::npos) e = s.size();
        s.replace(p, e - p, kTokens[rng.Below(20)]);
      }
      break;
    }
    case 6: {  // deep nesting around a value
      const size_t depth = rng.Chance(20) ? 100000 : rng.Below(80) + 1;
      const bool arrays = rng.Chance(50);
      std::string open, close;
      for (size_t i = 0; i < depth; ++i) {
        open += arrays ? "[" : "{\"a\":";
        close += arrays ? "]" : "}";
      }
      if (rng.Chance(30)) close.clear();  // and unterminated
      s.insert(at, open + "1" + close);
      break;
    }
    case 7:  // a random byte
      s.insert(s.begin() + static_cast<long>(at), static_cast<char>(rng.Below(256)));
      break;
    default: {  // invalid UTF-8 inside a string
      size_t q = s.find('"', at);
      if (q == std::string::npos) q = s.find('"');
      const char* bad[] = {"\xff", "\xfe\xfe", "\xc3", "\xed\xb2\x80", "\xc1\xbf", "\xf8\x88\x80\x80\x80"};
      if (q != std::string::npos) s.insert(q + 1, bad[rng.Below(6)]);
      break;
    }
  }
}

std::string Mutate(const std::string& seed, Rng& rng) {
  std::string s = seed;
  const size_t rounds = 1 + rng.Below(4);
  for (size_t r = 0; r < rounds; ++r) {
    // Tree mutations only on texts the daemon would parse (nlohmann::json's serialiser recurses).
    if (rng.Chance(50) && socnav::server::JsonNestingDepth(s) <= socnav::server::kMaxJsonDepth) {
      Json doc;
      try {
        doc = Json::parse(s);
      } catch (const Json::exception&) {
        MutateBytes(s, rng);
        continue;
      }
      MutateTree(doc, rng);
      s = doc.dump(-1, ' ', false, Json::error_handler_t::replace);
    } else {
      MutateBytes(s, rng);
    }
  }
  return s;
}

// The in-process target: the daemon's parsing rules, validation, and for valid specs expansion.
void SpecTarget(const std::string& text, const socnav::server::LayoutCatalog& catalog, std::map<std::string, long>& counts) {
  using namespace socnav::server;
  if (JsonNestingDepth(text) > kMaxJsonDepth) {
    ++counts["too_deep"];
    return;
  }
  Json spec;
  try {
    spec = Json::parse(text.empty() ? std::string("{}") : text);
  } catch (const Json::exception&) {
    ++counts["not_json"];
    return;
  }
  SpecLimits limits;
  limits.max_job_memory_bytes = 8.0 * 1073741824.0;
  const auto errors = ValidateExperiment(spec, catalog, limits);
  if (!errors.empty()) {
    for (const auto& e : errors) {
      if (e.message.empty()) throw std::runtime_error("a validation error without a message at " + e.field);
    }
    ++counts["refused"];
    return;
  }
  const Expansion e = Expand(spec, catalog);
  for (const auto& job : e.jobs) {
    if (job.kind == "train") (void)EstimateTrainMemory(job.spec);
    (void)job.spec.dump();
  }
  ++counts["accepted"];
}

// One raw HTTP exchange: sends `request`, half-closes, reads the answers. Returns the status codes found at
// the start of the answer and after each answer's headers (pipelined requests), or {-1} on a timeout.
std::vector<int> RawExchange(int port, const std::string& request, double timeout_s) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return {-2};
  }
  const int on = 1;
  setsockopt(fd, IPPROTO_TCP, 1 /* TCP_NODELAY */, &on, sizeof on);
  const auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  size_t sent = 0;
  fcntl(fd, F_SETFL, O_NONBLOCK);
  std::string answer;
  bool write_done = false, timed_out = false;
  while (true) {
    const double left = std::chrono::duration<double, std::milli>(deadline - Clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fd, static_cast<short>(POLLIN | (write_done ? 0 : POLLOUT)), 0};
    if (poll(&p, 1, static_cast<int>(left) + 1) <= 0) continue;
    if (!write_done && (p.revents & POLLOUT)) {
      const ssize_t n = send(fd, request.data() + sent, request.size() - sent, MSG_NOSIGNAL);
      if (n > 0) sent += static_cast<size_t>(n);
      if (n < 0 && errno != EAGAIN) write_done = true;  // the daemon closed early (e.g. after a 413)
      if (sent == request.size()) {
        shutdown(fd, SHUT_WR);
        write_done = true;
      }
    }
    if (p.revents & (POLLIN | POLLHUP | POLLERR)) {
      char buf[65536];
      const ssize_t n = recv(fd, buf, sizeof buf, 0);
      if (n > 0) {
        if (answer.size() < (4u << 20)) answer.append(buf, static_cast<size_t>(n));
      } else if (n == 0 || errno != EAGAIN) {
        break;
      }
    }
  }
  close(fd);
  if (timed_out) return {-1};
  std::vector<int> codes;
  for (size_t p = 0; (p = answer.find("HTTP/1.1 ", p)) != std::string::npos; p += 9) {
    if (p != 0 && answer[p - 1] != '\n') continue;  // a status line starts the answer or follows a line end
    if (p + 12 <= answer.size()) codes.push_back(std::atoi(answer.substr(p + 9, 3).c_str()));
  }
  return codes;
}

// Request templates of the raw target, over the routes other than submit. `{H}` is the Host header's value.
std::vector<std::string> RawTemplates() {
  auto get = [](const std::string& path, const std::string& extra = "") {
    return "GET " + path + " HTTP/1.1\r\nHost: {H}\r\n" + extra + "\r\n";
  };
  auto post = [](const std::string& path, const std::string& body, const std::string& extra = "") {
    return "POST " + path + " HTTP/1.1\r\nHost: {H}\r\nContent-Type: application/json\r\n" + extra +
           "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
  };
  const std::string lease = "X-Socnav-Lease: 00112233445566778899aabbccddeeff\r\n";
  return {
      get("/healthz"),
      get("/metrics"),
      get("/v1/experiments?limit=5&before=exp-000003"),
      get("/v1/experiments/exp-000001"),
      get("/v1/experiments/exp-000001/curves?points=500&series=train/return"),
      get("/v1/experiments/exp-000001/results", "Accept: text/csv\r\n"),
      get("/v1/report?experiments=exp-000001,exp-000002&source=paper"),
      get("/v1/jobs/job-000001"),
      get("/v1/jobs/job-000001/log"),
      get("/v1/jobs/job-000001/artifacts/policy.pt"),
      get("/v1/episodes/1"),
      get("/v1/layouts/WALLS-A"),
      get("/v1/models/t1/policy.json"),
      get("/%FF/../v1/experiments"),
      post("/v1/jobs/job-000001/claim", "{\"worker\":\"w\",\"pid\":1}", lease),
      post("/v1/jobs/job-000001/heartbeat", "{\"progress\":0.5,\"message\":\"m\"}", lease),
      post("/v1/jobs/job-000001/metrics", "{\"points\":[{\"series\":\"a\",\"step\":1,\"value\":2,\"wall_time\":3}]}",
           lease),
      post("/v1/jobs/job-000001/log", "{\"text\":\"line\\n\"}", lease),
      post("/v1/jobs/job-000001/result", "{\"state\":\"succeeded\",\"result\":{}}", lease),
      "PUT /v1/jobs/job-000001/artifacts/policy.pt HTTP/1.1\r\nHost: {H}\r\n" + lease +
          "Content-Type: application/octet-stream\r\nContent-Length: 4\r\n\r\nabcd",
      post("/v1/experiments/exp-000002/cancel", ""),
      "DELETE /v1/experiments/exp-000003 HTTP/1.1\r\nHost: {H}\r\n\r\n",
      "POST /v1/experiments HTTP/1.1\r\nHost: {H}\r\nContent-Type: application/json\r\nTransfer-Encoding: "
      "chunked\r\n\r\n5\r\n{\"a\":\r\n2\r\n1}\r\n0\r\n\r\n",
  };
}

const std::vector<std::string> kHttpTokens = {
    "%FF", "%00", "%2e%2e/", "?", "&", "=", "#", "\r\n", "\n", " ", "\t", "Content-Length: 99999999999999999999\r\n",
    "Content-Length: -1\r\n", "Transfer-Encoding: chunked\r\n", "Origin: http://evil.example\r\n",
    "Content-Type: text/plain\r\n", "Idempotency-Key: \xff\r\n", "X-Socnav-Lease: \r\n",
    "Authorization: Bearer x\r\n", "Host: evil.example\r\n", "points=500abc", "limit=5x", "limit=-1",
    "points=99999999999999999999", "series=\xff", "HTTP/1.0", "HTTP/9.9", "GET", "OPTIONS", "PATCH",
    "\xff", "\xc0\x80", "Range: bytes=5-1\r\n", "Expect: 100-continue\r\n", "ffffffffffffffff\r\n"};

std::string MutateHttp(const std::string& seed, Rng& rng) {
  std::string s = seed;
  const size_t rounds = 1 + rng.Below(3);
  for (size_t r = 0; r < rounds; ++r) {
    if (rng.Chance(50)) {
      s.insert(rng.Below(s.size() + 1), kHttpTokens[rng.Below(kHttpTokens.size())]);
    } else {
      MutateBytes(s, rng);
    }
  }
  return s;
}

// The input under test, written where a crash of the in-process target leaves it.
int g_current_fd = -1;
void SaveCurrent(const std::string& s) {
  if (g_current_fd < 0) return;
  if (ftruncate(g_current_fd, 0) != 0 || pwrite(g_current_fd, s.data(), s.size(), 0) < 0) return;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 20;
  long max_execs = -1;
  uint64_t seed = 1;
  bool json_out = false;
  std::string only;  // "spec" | "submit" | "raw": that target alone
  std::vector<std::string> corpus_dirs;
  std::string out_dir = (fs::temp_directory_path() / "socnav-fuzz-failures").string();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "fuzz_daemon: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--seconds") seconds = std::stod(next());
    else if (a == "--execs") max_execs = std::stol(next());
    else if (a == "--seed") seed = std::stoull(next());
    else if (a == "--corpus") corpus_dirs.push_back(next());
    else if (a == "--out") out_dir = next();
    else if (a == "--json") json_out = true;
    else if (a == "--only") only = next();
    else {
      std::cerr << "usage: fuzz_daemon [--seconds S] [--execs N] [--seed N] [--corpus DIR]... [--out DIR] [--only "
                   "spec|submit|raw] [--json]\n";
      return 2;
    }
  }
  const std::string root = socnav::test::RepoRoot();
  if (corpus_dirs.empty()) {
    corpus_dirs = {root + "/configs", root + "/configs/paper", root + "/configs/learner", root + "/tests/fuzz/corpus"};
  }
  std::vector<std::string> seeds;
  for (const auto& d : corpus_dirs) {
    std::error_code ec;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(d, ec)) {
      if (e.path().extension() == ".json") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());  // a fixed order, for determinism
    for (const auto& f : files) seeds.push_back(socnav::test::ReadFile(f.string()));
  }
  if (seeds.empty()) {
    std::cerr << "fuzz_daemon: no *.json seeds in the corpus folders\n";
    return 2;
  }
  fs::create_directories(out_dir);
  g_current_fd = open((out_dir + "/current").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);

  socnav::server::Service service;
  service.options.models_dir = root + "/models";
  socnav::server::LoadLayouts(service);
  service.catalog.models = socnav::server::ScanModels(service.options.models_dir);

  socnav::test::Daemon daemon({"--max-parallel", "0", "--models", root + "/models"}, "fuzz");
  daemon.Start();
  const std::string host = "127.0.0.1:" + std::to_string(daemon.port());
  httplib::Client client(daemon.url());
  client.set_keep_alive(true);
  client.set_read_timeout(60);
  client.set_write_timeout(60);
  // One valid submit first, outside the budget: it starts the daemon's validator process.
  {
    auto warm = client.Post("/v1/experiments", socnav::test::ReadFile(root + "/tests/fuzz/corpus/valid_baseline.json"), "application/json");
    if (!warm || warm->status != 201) {
      std::cerr << "fuzz_daemon: the warm-up submit failed: " << (warm ? warm->body : "no answer") << "\n"
                << daemon.LogTail() << "\n";
      return 1;
    }
  }

  const std::vector<std::string> templates = RawTemplates();
  Rng rng(seed);
  std::map<std::string, long> spec_counts;
  std::map<int, long> submit_codes, raw_codes;
  long execs = 0, spec_execs = 0, submit_execs = 0, raw_execs = 0, raw_no_answer = 0;
  long crashes = 0, hangs = 0, server_errors = 0, target_errors = 0;
  std::vector<std::string> failures;
  auto fail = [&](const std::string& what, const std::string& input) {
    const std::string file = out_dir + "/failure-" + std::to_string(failures.size()) + ".bin";
    std::ofstream(file, std::ios::binary) << input;
    failures.push_back(what + " (input: " + file + ")");
    std::cerr << "fuzz_daemon: " << what << "; input in " << file << "\n";
  };
  const auto t0 = Clock::now();
  bool daemon_dead = false;
  while ((max_execs < 0 || execs < max_execs) &&
         std::chrono::duration<double>(Clock::now() - t0).count() < seconds && !daemon_dead) {
    ++execs;
    size_t target = rng.Below(10);  // 6 in 10 in-process, 2 submits, 2 raw requests
    if (only == "spec") target = 0;
    if (only == "submit") target = 6;
    if (only == "raw") target = 8;
    if (target < 6) {
      const std::string input = Mutate(seeds[rng.Below(seeds.size())], rng);
      SaveCurrent(input);
      ++spec_execs;
      try {
        SpecTarget(input, service.catalog, spec_counts);
      } catch (const std::exception& e) {
        ++target_errors;
        fail(std::string("in-process spec target threw: ") + e.what(), input);
      }
    } else if (target < 8) {
      const std::string input = Mutate(seeds[rng.Below(seeds.size())], rng);
      ++submit_execs;
      httplib::Headers h;
      if (rng.Chance(10)) h.emplace("Idempotency-Key", "k" + std::to_string(rng.Below(8)));
      auto r = client.Post("/v1/experiments", h, input, "application/json");
      if (!r) {
        if (!socnav::test::Alive(daemon.pid())) {
          ++crashes;
          daemon_dead = true;
          fail("the daemon died on a submit", input);
        } else if (r.error() == httplib::Error::Read) {
          ++hangs;
          fail("no answer to a submit within 60 s", input);
        }
        continue;
      }
      ++submit_codes[r->status];
      if (r->status >= 500) {
        ++server_errors;
        fail("submit answered " + std::to_string(r->status) + ": " + r->body.substr(0, 300), input);
      }
    } else {
      std::string request = MutateHttp(templates[rng.Below(templates.size())], rng);
      for (size_t p; (p = request.find("{H}")) != std::string::npos;) request.replace(p, 3, host);
      ++raw_execs;
      const auto codes = RawExchange(daemon.port(), request, 30);
      if (!socnav::test::Alive(daemon.pid())) {
        ++crashes;
        daemon_dead = true;
        fail("the daemon died on a raw request", request);
        break;
      }
      if (codes == std::vector<int>{-1}) {
        ++hangs;
        fail("no answer to a raw request within 30 s", request);
        continue;
      }
      if (codes.empty()) ++raw_no_answer;  // e.g. a request cut off before its headers ended
      for (int c : codes) {
        ++raw_codes[c];
        if (c >= 500) {
          ++server_errors;
          fail("a raw request answered " + std::to_string(c), request);
        }
      }
    }
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  // The daemon's own count of 5xx answers, as a check on the client side's.
  long metrics_5xx = -1;
  if (!daemon_dead) {
    httplib::Client c(daemon.url());
    auto m = c.Get("/metrics");
    auto hz = c.Get("/healthz");
    if (!m || m->status != 200 || !hz || hz->status != 200) {
      fail("the daemon is not healthy after the run", "");
    } else {
      metrics_5xx = 0;
      std::istringstream lines(m->body);
      for (std::string line; std::getline(lines, line);) {
        if (line.rfind("socnav_http_responses_total{code=\"5", 0) == 0) {
          metrics_5xx += std::stol(line.substr(line.rfind(' ') + 1));
        }
      }
      if (metrics_5xx > 0 && server_errors == 0) fail("/metrics counts 5xx answers the fuzzer did not see", "");
    }
  }
  Json report = {{"seed", seed},
                 {"seconds", elapsed},
                 {"corpus_seeds", seeds.size()},
                 {"executions", execs},
                 {"executions_per_second", execs / std::max(elapsed, 1e-9)},
                 {"spec", {{"executions", spec_execs}, {"outcomes", spec_counts}}},
                 {"submit", {{"executions", submit_execs}, {"status_codes", Json::object()}}},
                 {"raw", {{"executions", raw_execs}, {"closed_without_answer", raw_no_answer},
                          {"status_codes", Json::object()}}},
                 {"crashes", crashes},
                 {"hangs", hangs},
                 {"server_errors_5xx", server_errors},
                 {"daemon_5xx_in_metrics", metrics_5xx},
                 {"in_process_errors", target_errors},
                 {"failures", failures}};
  for (const auto& [c, n] : submit_codes) report["submit"]["status_codes"][std::to_string(c)] = n;
  for (const auto& [c, n] : raw_codes) report["raw"]["status_codes"][std::to_string(c)] = n;
  std::cout << (json_out ? report.dump() : report.dump(2)) << "\n";
  if (g_current_fd >= 0) {
    close(g_current_fd);
    fs::remove(out_dir + "/current");
  }
  if (!failures.empty()) {
    std::cerr << "fuzz_daemon: " << failures.size() << " failure(s); daemon log:\n" << daemon.LogTail() << "\n";
    return 1;
  }
  return 0;
}
