// Integration tests of socnavd: the real daemon on a loopback port, real worker processes running short real
// train and eval jobs, a real SQLite file in a temporary folder.
#include <algorithm>
#include <signal.h>
#include <sys/wait.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "tests/daemon_harness.h"

namespace socnav::test {
namespace {

using namespace std::chrono_literals;

std::string Submit(Daemon& d, const Json& spec, const httplib::Headers& h = {}) {
  auto r = d.Post("/v1/experiments", spec.dump(), h);
  if (!r) ADD_FAILURE() << "no answer to submit";
  if (!r) return "";
  EXPECT_EQ(r->status, 201) << r->body;
  EXPECT_EQ(r->get_header_value("Location").rfind("/v1/experiments/exp-", 0), 0u);
  return Json::parse(r->body).value("id", "");
}

Json Job(Daemon& d, const std::string& id) { return d.GetJson("/v1/jobs/" + id); }

bool HasArtifact(const Json& job, const std::string& name) {
  for (const auto& a : job["artifacts"]) {
    if (a["name"] == name) return true;
  }
  return false;
}

// All stored points of every series (the store answers raw points while a series has <= N of them).
std::set<std::tuple<std::string, double, double>> AllPoints(Daemon& d, const std::string& exp) {
  std::set<std::tuple<std::string, double, double>> out;
  const Json c = d.GetJson("/v1/experiments/" + exp + "/curves?points=5000");
  for (const auto& s : c["series"]) {
    for (const auto& p : s["points"]) out.insert({s["name"].get<std::string>(), p[0].get<double>(), p[1].get<double>()});
  }
  return out;
}

TEST(ServerIntegration, SubmitPollResultsEndToEnd) {
  Daemon d;
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("e2e", 300, true));
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_EQ(done["progress"], 1.0);
  ASSERT_EQ(done["jobs"].size(), 2u);
  EXPECT_EQ(done["jobs"][0]["kind"], "train");
  EXPECT_EQ(done["jobs"][1]["kind"], "eval");
  EXPECT_EQ(done["jobs"][1]["depends_on"][0], done["jobs"][0]["id"]);

  const Json results = d.GetJson("/v1/experiments/" + exp + "/results");
  ASSERT_EQ(results["rows"].size(), 1u);
  const Json& row = results["rows"][0];
  EXPECT_EQ(row["policy"], "tiny");
  EXPECT_EQ(row["layout"], "WALLS-A");
  EXPECT_EQ(row["episodes"], 3);
  EXPECT_EQ(row["profile"], "paper") << "a spec that names no pedestrian profile runs the paper's";
  EXPECT_EQ(row["train_profile"], "paper");
  const double total = row["S"].get<double>() + row["C"].get<double>() + row["TO"].get<double>();
  EXPECT_NEAR(total, 100.0, 1e-6);
  ASSERT_EQ(row["episodes_recorded"].size(), 1u);
  const Json episode = d.GetJson("/v1/episodes/" + row["episodes_recorded"][0].get<std::string>());
  EXPECT_EQ(episode["format"], "socnav-episode/1");

  auto csv = d.Get("/v1/experiments/" + exp + "/results", {{"Accept", "text/csv"}});
  ASSERT_TRUE(csv);
  EXPECT_EQ(csv->body.rfind("policy,layout,pedestrians,profile,runs,episodes,S,C,PC,OC,TO,PSO,", 0), 0u) << csv->body;

  const Json curves = d.GetJson("/v1/experiments/" + exp + "/curves?points=3");
  ASSERT_FALSE(curves["series"].empty());
  for (const auto& s : curves["series"]) EXPECT_LE(s["points"].size(), 3u) << s["name"];

  const Json train = Job(d, done["jobs"][0]["id"]);
  EXPECT_TRUE(HasArtifact(train, "policy.json")) << train["artifacts"].dump();
  auto policy = d.Get("/v1/jobs/" + train["id"].get<std::string>() + "/artifacts/policy.json");
  ASSERT_TRUE(policy);
  EXPECT_EQ(policy->status, 200);
  auto log = d.Get("/v1/jobs/" + train["id"].get<std::string>() + "/log");
  ASSERT_TRUE(log);
  EXPECT_NE(log->body.find("claimed"), std::string::npos) << log->body;

  // socnav-report's export carries each training's perf summary beside the results.
  {
    const std::string out = MakeTempDir("export");
    const std::string cmd = std::string(SOCNAV_REPORT_PATH) + " --data " + d.data_dir() + "/data --all --export " +
                            out + " --out " + out + "/r.md 2>" + out + "/err";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    std::ifstream f(out + "/" + exp + "/trainings.json");
    ASSERT_TRUE(f) << "no trainings.json in the export";
    const Json trainings = Json::parse(f);
    ASSERT_EQ(trainings.size(), 1u) << trainings.dump();
    const Json& t = trainings[0];
    EXPECT_EQ(t["job"], train["id"]);
    EXPECT_EQ(t["policy"], "tiny");
    EXPECT_EQ(t["state"], "succeeded");
    EXPECT_EQ(t["attempts"], 1);
    EXPECT_LE(t["started_at"].get<double>(), t["finished_at"].get<double>());
    ASSERT_TRUE(t["perf"].is_object()) << t.dump();
    EXPECT_GT(t["perf"]["wall_s"].get<double>(), 0.0);
    EXPECT_TRUE(t["perf"]["blas_core"].is_string()) << t["perf"].dump();
  }

  auto metrics = d.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("socnav_job_outcomes_total{outcome=\"succeeded\"} 2"), std::string::npos);
  EXPECT_NE(metrics->body.find("socnav_queue_depth 0"), std::string::npos);

  auto del = d.Delete("/v1/experiments/" + exp);
  ASSERT_TRUE(del);
  EXPECT_EQ(del->status, 204);
  EXPECT_EQ(d.Get("/v1/experiments/" + exp)->status, 404);
  EXPECT_FALSE(std::filesystem::exists(d.data_dir() + "/data/artifacts/" + train["id"].get<std::string>()));
}

// Procedural test layouts evaluated as a family: the results sum up S over the family's layouts.
TEST(ServerIntegration, ProceduralLayoutsAreSummedUpAsAFamily) {
  Daemon d;
  d.Start();
  const Json spec = {
      {"name", "proc family"},
      {"policies", {{{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}}},
      {"evaluate",
       {{"layouts", {{"PROC-TEST-1", {1}}, {"PROC-TEST-2", {1}}, {"PROC-TEST-3", {1}}, {"WALLS-A", {1}}}},
        {"runs", 1},
        {"episodes", 4}}}};
  const std::string exp = Submit(d, spec);
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  const Json results = d.GetJson("/v1/experiments/" + exp + "/results");
  std::vector<double> s;  // PROC-TEST-1..3 are PROC-1000000..1000002
  for (const Json& r : results["rows"]) {
    if (r["layout"].get<std::string>().rfind("PROC-100000", 0) == 0) s.push_back(r["S"].get<double>());
  }
  ASSERT_EQ(s.size(), 3u) << results.dump(2);
  std::sort(s.begin(), s.end());
  ASSERT_EQ(results["families"].size(), 1u) << "WALLS-A is in no family: " << results["families"].dump(2);
  const Json& f = results["families"][0];
  EXPECT_EQ(f["policy"], "ROS-NAV");
  EXPECT_EQ(f["family"], "PROC-TEST");
  EXPECT_EQ(f["pedestrians"], 1);
  EXPECT_EQ(f["cells"], 3);
  EXPECT_EQ(f["S"]["layouts"], 3);
  EXPECT_DOUBLE_EQ(f["S"]["median"].get<double>(), s[1]);
  EXPECT_DOUBLE_EQ(f["S"]["min"].get<double>(), s[0]);
  EXPECT_DOUBLE_EQ(f["S"]["worst_decile_mean"].get<double>(), s[0]);
  EXPECT_NEAR(f["S"]["mean"].get<double>(), (s[0] + s[1] + s[2]) / 3, 1e-9);
  // Their drawings are served by the names the rows (and recorded episodes) carry, as for shipped layouts.
  for (const Json& r : results["rows"]) {
    const std::string name = r["layout"];
    auto drawing = d.Get("/v1/layouts/" + name);
    ASSERT_TRUE(drawing);
    ASSERT_EQ(drawing->status, 200) << name << ": " << drawing->body;
    EXPECT_FALSE(Json::parse(drawing->body)["obstacles"].empty()) << name;
  }
  EXPECT_EQ(d.Get("/v1/layouts/PROC-99999999999")->status, 404);
}

// FLAT-500001 at 6 pedestrians: some robot starts leave too few of its start areas 1.5 m away. The cell
// still completes; its row counts the episodes drawn again.
TEST(ServerIntegration, EpisodesThatCannotBeSetUpAreRedrawnAndCounted) {
  Daemon d;
  d.Start();
  const Json spec = {{"name", "redraws"},
                     {"policies", {{{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}}},
                     {"evaluate",
                      {{"layouts", {{"FLAT-500001", {6}}}},
                       {"runs", 1},
                       {"episodes", 30},
                       {"record", 0},
                       {"env", {{"max_steps", 3}}}}}};
  const std::string exp = Submit(d, spec);
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  const Json row = d.GetJson("/v1/experiments/" + exp + "/results")["rows"][0];
  EXPECT_EQ(row["episodes"], 30);
  EXPECT_GT(row["redrawn"].get<long>(), 0) << row.dump();
}

// An exported policy in the models folder is evaluated by name, beside a baseline, without training.
TEST(ServerIntegration, ModelPolicyIsEvaluatedFromTheModelsFolder) {
  Daemon d({"--models", RepoRoot() + "/models"});
  d.Start();
  const Json models = d.GetJson("/v1/models");
  ASSERT_FALSE(models["models"].empty()) << models.dump();
  EXPECT_EQ(models["models"][0]["name"], "t1");
  auto unknown = d.Post("/v1/experiments", Json({{"name", "m"},
                                                 {"policies", {{{"name", "x"}, {"model", "nope"}}}},
                                                 {"evaluate", {{"layouts", {{"WALLS-A", {1}}}}}}})
                                               .dump(),
                        {{"Content-Type", "application/json"}});
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 422);
  EXPECT_NE(unknown->body.find("policies[0].model"), std::string::npos) << unknown->body;

  const Json spec = {{"name", "committed T1 on WALLS-A"},
                     {"policies", {{{"name", "T1 (models/t1)"}, {"model", "t1"}}}},
                     {"evaluate", {{"layouts", {{"WALLS-A", {1}}}}, {"runs", 1}, {"episodes", 3}, {"record", 0}}}};
  const std::string exp = Submit(d, spec);
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  ASSERT_EQ(done["jobs"].size(), 1u);
  const Json row = d.GetJson("/v1/experiments/" + exp + "/results")["rows"][0];
  EXPECT_EQ(row["policy"], "T1 (models/t1)");
  EXPECT_EQ(row["episodes"], 3);
  EXPECT_TRUE(row["train_profile"].is_null());
  // The stored spec says what the model was trained on, as its policy.json does.
  const Json stored = d.GetJson("/v1/experiments/" + exp)["spec"]["policies"][0];
  EXPECT_EQ(stored["model_info"]["layouts"], Json({"WALLS-A", "WALLS-B", "WALLS-F"})) << stored.dump();
  EXPECT_EQ(stored["model_info"]["profile"], "paper");
}

// A model exported into the models folder while the daemon runs is listed, served and evaluated by name
// without a restart; before it is there, a spec naming it is refused.
TEST(ServerIntegration, ModelExportedAfterStartIsEvaluatedWithoutARestart) {
  const std::string models = MakeTempDir("models");
  Daemon d({"--models", models});
  d.Start();
  EXPECT_TRUE(d.GetJson("/v1/models")["models"].empty());
  const Json spec = {{"name", "a model exported after the start"},
                     {"policies", {{{"name", "fresh"}, {"model", "fresh"}}}},
                     {"evaluate", {{"layouts", {{"WALLS-A", {1}}}}, {"runs", 1}, {"episodes", 2}, {"record", 0}}}};
  auto refused = d.Post("/v1/experiments", spec.dump(), {{"Content-Type", "application/json"}});
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 422) << refused->body;
  EXPECT_NE(refused->body.find("policies[0].model"), std::string::npos) << refused->body;
  EXPECT_EQ(d.Get("/v1/models/fresh/policy.json")->status, 404);

  std::filesystem::create_directories(models + "/fresh");
  std::filesystem::copy_file(RepoRoot() + "/models/t1/policy.json", models + "/fresh/policy.json");
  const Json listed = d.GetJson("/v1/models")["models"];
  ASSERT_EQ(listed.size(), 1u) << listed.dump();
  EXPECT_EQ(listed[0]["name"], "fresh");
  EXPECT_EQ(d.Get("/v1/models/fresh/policy.json")->status, 200);
  const std::string exp = Submit(d, spec);
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_EQ(d.GetJson("/v1/experiments/" + exp + "/results")["rows"][0]["episodes"], 2);
}

// The reproduction ledger through the daemon: a finished ROS-NAV experiment fills the paper's ROS-NAV cells
// of WALLS-I with 4 pedestrians (Tables II and IV), with a verdict; what did not run stays missing.
TEST(ServerIntegration, ReportJudgesFinishedExperimentsAgainstThePaper) {
  Daemon d;
  d.Start();
  const Json spec = {{"name", "Table IV: ROS-NAV, tiny"},
                     {"policies", {{{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}}},
                     {"evaluate", {{"layouts", {{"WALLS-I", {4}}}}, {"runs", 2}, {"episodes", 2}, {"record", 0}}}};
  const std::string exp = Submit(d, spec);
  ASSERT_FALSE(exp.empty());
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();

  const Json rep = d.GetJson("/v1/report?experiments=" + exp);
  EXPECT_EQ(rep["format"], "socnav-reproduction/1");
  ASSERT_EQ(rep["experiments"].size(), 1u);
  EXPECT_EQ(rep["experiments"][0]["table"], "IV");
  ASSERT_EQ(rep["profiles"].size(), 1u);
  const Json& g = rep["profiles"][0];
  EXPECT_EQ(g["profile"], "paper");
  int measured = 0;
  for (const auto& row : g["rows"]) {
    const bool ros_i4 = row["policy"] == "ROS-NAV" && row["test"] == "WALLS-I" && row["pedestrians"] == 4;
    for (const auto& [metric, m] : row["metrics"].items()) {
      if (!ros_i4) {
        EXPECT_EQ(m["verdict"], "missing") << row.dump();
        continue;
      }
      ++measured;
      EXPECT_EQ(row["ours"]["experiment"], exp);
      EXPECT_EQ(m["episodes"], 4);
      EXPECT_EQ(m["seeds"], 1);
      EXPECT_TRUE(m["verdict"] == "reproduced" || m["verdict"] == "better" || m["verdict"] == "worse") << m.dump();
      const double mean = m["mean"];
      EXPECT_LE(m["ci"][0].get<double>(), mean);
      EXPECT_GE(m["ci"][1].get<double>(), mean);
    }
  }
  EXPECT_EQ(measured, 12) << "S, C, PC, OC, TO, PSO of Table II's and Table IV's ROS-NAV rows";
  // Claim 3 also needs T1: not yet run.
  EXPECT_EQ(g["claims"][2]["verdict"], "not yet run");

  auto md = d.Get("/v1/report?experiments=" + exp, {{"Accept", "text/markdown"}});
  ASSERT_TRUE(md);
  EXPECT_EQ(md->status, 200);
  EXPECT_EQ(md->get_header_value("Content-Type").rfind("text/markdown", 0), 0u);
  EXPECT_NE(md->body.find("## Pedestrian profile: paper"), std::string::npos);
  EXPECT_NE(md->body.find("| " + exp + " |"), std::string::npos) << md->body.substr(0, 2000);

  EXPECT_EQ(d.GetJson("/v1/report")["experiments"].size(), 1u);  // no ids: every stored experiment
  auto unknown = d.Get("/v1/report?experiments=" + exp + ",exp-999999");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
  EXPECT_NE(unknown->body.find("no experiment exp-999999"), std::string::npos) << unknown->body;
  auto bad = d.Get("/v1/report?experiments=table2");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  EXPECT_EQ(bad->get_header_value("Content-Type"), "application/problem+json");

  // socnav-report reads the same store (the daemon still running) and exports the raw data; the report made
  // again from the exported files alone has the same verdicts and figures.
  const std::string out = MakeTempDir("report");
  const std::string report = SOCNAV_REPORT_PATH;
  const std::string from_store = report + " --data " + d.data_dir() + "/data --all --export " + out + "/raw --json " +
                                 out + "/a.json --out " + out + "/a.md 2>" + out + "/a.err";
  ASSERT_EQ(std::system(from_store.c_str()), 0) << from_store;
  const std::string from_files =
      report + " --exported " + out + "/raw --note 'Scope: the test experiment.' --json " + out + "/b.json --out " +
      out + "/b.md 2>" + out + "/b.err";
  ASSERT_EQ(std::system(from_files.c_str()), 0) << from_files;
  EXPECT_TRUE(std::filesystem::exists(out + "/raw/" + exp + "/spec.json"));
  auto read = [](const std::string& path) {
    std::ifstream f(path);
    return Json::parse(f);
  };
  Json a = read(out + "/a.json"), b = read(out + "/b.json");
  EXPECT_EQ(a["profiles"], rep["profiles"]) << "socnav-report --data and GET /v1/report agree";
  EXPECT_EQ(a["profiles"], b["profiles"]) << "the exported files give the same ledger";
  EXPECT_EQ(b["experiments"][0]["id"], exp);
  EXPECT_EQ(b.value("note", ""), "Scope: the test experiment.");
  {
    std::ifstream md(out + "/b.md");
    const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("\n\nScope: the test experiment.\n\n## Sources"), std::string::npos) << "the note under the title";
  }
  const std::string bad_call = report + " --data " + out + "/nowhere --all 2>" + out + "/c.err";
  EXPECT_EQ(WEXITSTATUS(std::system(bad_call.c_str())), 2) << "a folder without socnav.db is refused";
  EXPECT_FALSE(std::filesystem::exists(out + "/nowhere")) << "and not created";
}

TEST(ServerIntegration, InvalidSpecsGetProblemJsonAndNothingIsStored) {
  Daemon d;
  d.Start();
  const Json good = TinyExperiment("bad", 300, true);
  struct Case {
    std::string what;
    std::string body;
    int status;
    std::vector<std::string> fields;
  };
  auto with = [&](const std::function<void(Json&)>& edit) {
    Json s = good;
    edit(s);
    return s.dump();
  };
  const std::vector<Case> cases = {
      {"not JSON", "{\"name\": ", 400, {"$"}},
      {"not an object", "[1, 2]", 422, {"$"}},
      {"unknown top key", with([](Json& s) { s["colour"] = "red"; }), 422, {"colour"}},
      {"missing name", with([](Json& s) { s.erase("name"); }), 422, {"name"}},
      {"unknown layout", with([](Json& s) { s["policies"][0]["train"]["layouts"] = {"WALLS-Z"}; }), 422,
       {"policies[0].train.layouts[0]"}},
      {"layout as a path", with([](Json& s) { s["evaluate"]["layouts"] = {{"../../etc/passwd", 1}}; }), 422,
       {"evaluate.layouts.../../etc/passwd"}},
      {"unknown training set", with([](Json& s) {
         s["policies"][0]["train"].erase("layouts");
         s["policies"][0]["train"]["set"] = "T9";
       }), 422, {"policies[0].train.set"}},
      {"out of range and wrong types, all named", with([](Json& s) {
         s["policies"][0]["train"]["env_steps"] = 1;
         s["policies"][0]["train"]["seeds"] = {1, "two"};
         s["evaluate"]["runs"] = 0;
         s["evaluate"]["episodes"] = "many";
       }), 422, {"policies[0].train.env_steps", "policies[0].train.seeds[1]", "evaluate.runs", "evaluate.episodes"}},
      {"too many pedestrians for the layout", with([](Json& s) { s["evaluate"]["layouts"]["WALLS-A"] = {99}; }),
       422, {"evaluate.layouts.WALLS-A[0]"}},
      {"duplicate policy names", with([](Json& s) { s["policies"].push_back(s["policies"][0]); }), 422,
       {"policies[1].name"}},
      {"train and baseline at once", with([](Json& s) { s["policies"][0]["baseline"] = "orca"; }), 422,
       {"policies[0]"}},
      {"bad SAC override (worker validator)", with([](Json& s) { s["policies"][0]["train"]["sac"]["batch_size"] = 0; }),
       422, {"policies[0].train.sac.batch_size"}},
      {"unknown SAC key (worker validator)", with([](Json& s) { s["policies"][0]["train"]["sac"]["lr_typo"] = 1; }),
       422, {"policies[0].train.sac.lr_typo"}},
  };
  for (const auto& c : cases) {
    auto r = d.Post("/v1/experiments", c.body);
    ASSERT_TRUE(r) << c.what;
    EXPECT_EQ(r->status, c.status) << c.what << ": " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << c.what;
    const Json p = Json::parse(r->body);
    EXPECT_EQ(p["status"], c.status) << c.what;
    std::set<std::string> fields;
    for (const auto& e : p.value("errors", Json::array())) fields.insert(e["field"].get<std::string>());
    for (const auto& f : c.fields) EXPECT_TRUE(fields.count(f)) << c.what << ": no error for " << f << " in " << r->body;
    if (c.status == 422) {  // the detail counts the errors, in the right number
      const size_t n = p.value("errors", Json::array()).size();
      const std::string counted = n == 1 ? "1 field of the experiment spec is invalid"
                                         : std::to_string(n) + " fields of the experiment spec are invalid";
      EXPECT_NE(p.value("detail", "").find(counted), std::string::npos) << c.what << ": " << r->body;
    }
  }
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);
  std::this_thread::sleep_for(300ms);
  EXPECT_TRUE(FindProcesses({"socnav-worker serve", d.data_dir() + "/"}).empty());
}

TEST(ServerIntegration, FiftyConcurrentSubmitsWithOneKeyMakeOneExperiment) {
  Daemon d({"--http-threads", "16"});
  d.Start();
  const std::string body = TinyExperiment("idem", 300, false).dump();
  std::vector<std::thread> threads;
  std::vector<int> status(50, 0);
  std::vector<std::string> ids(50);
  for (int i = 0; i < 50; ++i) {
    threads.emplace_back([&, i] {
      // A client that got no answer at all (the connection refused or reset: 50 connects at once overflow the
      // listen backlog of cpp-httplib, 5) submits again under the same key: what the key is for.
      for (int attempt = 0; attempt < 5; ++attempt) {
        auto r = d.Post("/v1/experiments", body, {{"Idempotency-Key", "one-key"}});
        if (!r) {
          std::this_thread::sleep_for(std::chrono::milliseconds(200 * (attempt + 1)));
          continue;
        }
        status[i] = r->status;
        ids[i] = Json::parse(r->body).value("id", "");
        return;
      }
    });
  }
  for (auto& t : threads) t.join();
  int created = 0;
  for (int i = 0; i < 50; ++i) {
    EXPECT_TRUE(status[i] == 201 || status[i] == 200) << status[i];
    EXPECT_EQ(ids[i], ids[0]);
    created += status[i] == 201;
  }
  // One 201 at most (a creating answer may be the one lost on a reset connection), and one experiment stored.
  EXPECT_LE(created, 1);
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 1u);
  // The same key with another body is refused.
  auto other = d.Post("/v1/experiments", TinyExperiment("other", 400, false).dump(), {{"Idempotency-Key", "one-key"}});
  ASSERT_TRUE(other);
  EXPECT_EQ(other->status, 422);
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 1u);
  d.Post("/v1/experiments/" + ids[0] + "/cancel", "");
  d.WaitExperiment(ids[0], {"cancelled", "succeeded"}, 60s);
}

TEST(ServerIntegration, KilledWorkerIsRetriedAndResumesFromCheckpoint) {
  Daemon d({"--retry-backoff", "0.5", "--lease-timeout", "10"});
  d.Start();
  const std::string exp = Submit(d, PacedExperiment("kill-worker", 3000, false, 500));
  const Json e = d.GetJson("/v1/experiments/" + exp);
  const std::string job = e["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    return HasArtifact(j, "checkpoint") && j["worker_pid"].is_number() && j["state"] == "running";
  }, 180s)) << j.dump(2) << d.LogTail();
  const pid_t pid = j["worker_pid"].get<pid_t>();
  ASSERT_EQ(kill(pid, SIGKILL), 0);
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2);
  j = Job(d, job);
  if (j["attempts"] == 1) GTEST_SKIP() << "the job finished before the kill landed";
  EXPECT_EQ(j["attempts"], 2);
  EXPECT_EQ(j["failures"], 1);
  auto log = d.Get("/v1/jobs/" + job + "/log");
  EXPECT_NE(log->body.find("killed by signal 9"), std::string::npos) << log->body;
  EXPECT_NE(log->body.find("resuming from its checkpoint"), std::string::npos) << log->body;
  EXPECT_FALSE(Alive(pid));
}

TEST(ServerIntegration, DaemonKilledMidRunRestartsAndCompletesKeepingMetrics) {
  Daemon d({"--lease-timeout", "10", "--kill-grace", "5"});
  d.Start();
  const std::string exp = Submit(d, PacedExperiment("kill-daemon", 3000, true, 500));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  std::set<std::tuple<std::string, double, double>> before;
  ASSERT_TRUE(WaitFor([&] {
    const Json j = Job(d, job);
    if (j["state"] != "running" || !HasArtifact(j, "checkpoint")) return false;
    before = AllPoints(d, exp);
    return before.size() >= 3;
  }, 180s)) << d.LogTail();
  d.Kill(SIGKILL);
  // Its workers are told to stop when the daemon dies; none may be left reporting to the dead port.
  EXPECT_TRUE(WaitFor([&] { return FindProcesses({"socnav-worker", d.data_dir() + "/"}).empty(); }, 30s));
  d.Restart();
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 300s);
  ASSERT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  const auto after = AllPoints(d, exp);
  for (const auto& p : before) {
    EXPECT_TRUE(after.count(p)) << "lost metric " << std::get<0>(p) << " at step " << std::get<1>(p);
  }
  EXPECT_GE(Job(d, job)["attempts"].get<int>(), 2);
  EXPECT_EQ(d.GetJson("/v1/experiments/" + exp + "/results")["rows"][0]["episodes"], 3);
}

// A training alone on the machine is granted its cores and runs its SAC update on two lanes (the critics side
// by side; sac_test checks the weights are bit-identical); once a second job runs, a heartbeat answer takes
// the second core back. The job's log says which.
TEST(ServerIntegration, ATrainingAloneGetsTheCoresAndGivesOneBackWhenAnotherStarts) {
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  if (cores < 2) GTEST_SKIP() << "one core: nothing to share";
  Daemon d({"--lease-timeout", "5", "--max-parallel", "2", "--kill-grace", "3"});
  d.Start();
  auto log_of = [&](const std::string& job) {
    auto r = d.Get("/v1/jobs/" + job + "/log");
    return r && r->status == 200 ? r->body : std::string();
  };
  const std::string a = Submit(d, TinyExperiment("alone", 50000000, false, 0));
  const std::string job_a = d.GetJson("/v1/experiments/" + a)["jobs"][0]["id"];
  const std::string granted = "SAC update on 2 lanes (cores granted: " + std::to_string(cores) + ")";
  ASSERT_TRUE(WaitFor([&] { return log_of(job_a).find(granted) != std::string::npos; }, 90s))
      << log_of(job_a) << d.LogTail();
  const std::string b = Submit(d, TinyExperiment("second", 50000000, false, 0));
  const std::string job_b = d.GetJson("/v1/experiments/" + b)["jobs"][0]["id"];
  ASSERT_TRUE(WaitFor([&] { return Job(d, job_b)["state"] == "running"; }, 60s)) << d.LogTail();
  if (cores / 2 < 2) {
    EXPECT_TRUE(WaitFor([&] { return log_of(job_a).find("SAC update on 1 lane (cores granted: 1)") != std::string::npos; },
                        60s))
        << log_of(job_a);
    EXPECT_TRUE(WaitFor([&] { return log_of(job_b).find("SAC update on") == std::string::npos &&
                                     Job(d, job_b)["progress"].get<double>() > 0; }, 60s))
        << "the second job, never alone, stays on one lane: " << log_of(job_b);
  }
  for (const std::string& e : {a, b}) EXPECT_EQ(d.Post("/v1/experiments/" + e + "/cancel", "")->status, 202);
  for (const std::string& e : {a, b}) d.WaitExperiment(e, {"cancelled", "succeeded", "failed"}, 60s);
}

TEST(ServerIntegration, CancelLeavesNoProcessOfTheJob) {
  Daemon d({"--kill-grace", "3"});
  d.Start();
  const std::string exp = Submit(d, TinyExperiment("cancel", 1000000, true, 0));
  const std::string job = d.GetJson("/v1/experiments/" + exp)["jobs"][0]["id"];
  Json j;
  ASSERT_TRUE(WaitFor([&] {
    j = Job(d, job);
    return j["worker_pid"].is_number() && j["state"] == "running";
  }, 60s)) << d.LogTail();
  const pid_t pid = j["worker_pid"].get<pid_t>();
  auto r = d.Post("/v1/experiments/" + exp + "/cancel", "");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202);
  const Json done = d.WaitExperiment(exp, {"cancelled", "succeeded", "failed"}, 60s);
  EXPECT_EQ(done["status"], "cancelled") << done.dump(2);
  for (const auto& jj : done["jobs"]) EXPECT_EQ(jj["state"], "cancelled") << jj.dump();
  // The worker reports its stop before it exits; within the kill grace (3 s) nothing of it is left.
  EXPECT_TRUE(WaitFor([&] { return !Alive(pid); }, 5s));
  EXPECT_TRUE(FindProcesses({"--job " + job, d.data_dir() + "/"}).empty());
  EXPECT_TRUE(WaitFor([&] { return kill(-pid, 0) == -1; }, 5s)) << "the job's process group still has members";
  auto del = d.Delete("/v1/experiments/" + exp);
  EXPECT_EQ(del->status, 204);
}

TEST(ServerIntegration, BearerTokenGuardsMutatingCallsOnly) {
  Daemon d({"--token", "s3cret"});
  d.Start();
  const std::string body = TinyExperiment("auth", 300, false).dump();
  auto none = d.Post("/v1/experiments", body);
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 401);
  EXPECT_EQ(none->get_header_value("Content-Type"), "application/problem+json");
  auto wrong = d.Post("/v1/experiments", body, {{"Authorization", "Bearer nope"}});
  EXPECT_EQ(wrong->status, 401);
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);  // reads stay open
  const std::string exp = Submit(d, Json::parse(body), {{"Authorization", "Bearer s3cret"}});
  // The workers carry the token too: the job completes.
  const Json done = d.WaitExperiment(exp, {"succeeded", "failed", "cancelled"}, 240s);
  EXPECT_EQ(done["status"], "succeeded") << done.dump(2) << d.LogTail();
  EXPECT_EQ(d.Delete("/v1/experiments/" + exp)->status, 401);
  EXPECT_EQ(d.Delete("/v1/experiments/" + exp, {{"Authorization", "Bearer s3cret"}})->status, 204);
}

TEST(ServerIntegration, AuthOffAcceptsMutatingCallsAndOversizedBodiesGet413) {
  Daemon d({"--max-body", "4096"});
  d.Start();
  Json big = TinyExperiment("big", 300, false);
  big["description"] = std::string(10000, 'x');
  auto r = d.Post("/v1/experiments", big.dump());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_EQ(d.GetJson("/v1/experiments")["items"].size(), 0u);
  // Without a token, a mutating call needs no Authorization.
  const std::string exp = Submit(d, TinyExperiment("small", 300, false));
  EXPECT_EQ(d.Post("/v1/experiments/" + exp + "/cancel", "")->status, 202);
  d.WaitExperiment(exp, {"cancelled", "succeeded"}, 60s);
  // And the service endpoints.
  EXPECT_EQ(d.GetJson("/healthz")["status"], "ok");
  EXPECT_EQ(d.Get("/v1/nothing-here")->status, 404);
}

TEST(ServerIntegration, OpenApiDocumentPassesTheLinter) {
  const std::string redocly = RepoRoot() + "/tests/openapi/node_modules/.bin/redocly";
  if (!std::filesystem::exists(redocly)) {
    GTEST_SKIP() << "no linter: run `npm ci --prefix tests/openapi` (scripts/setup.sh does)";
  }
  Daemon d;
  d.Start();
  auto r = d.Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const std::string file = d.data_dir() + "/openapi.json";
  std::ofstream(file) << r->body;
  const std::string cmd = redocly + " lint --format=stylish " + file + " > " + d.data_dir() + "/lint.txt 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream f(d.data_dir() + "/lint.txt");
  std::stringstream out;
  out << f.rdbuf();
  EXPECT_EQ(rc, 0) << out.str();
}

}  // namespace
}  // namespace socnav::test
