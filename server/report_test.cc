// The verdict logic of the reproduction report on hand-made results: cells that reproduce, come out better,
// worse or missing; every claim holding on the paper's own numbers and failing where a condition breaks.
#include "server/report.h"
#include "server/spec.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace socnav::server::report {
namespace {

std::vector<PaperRow> Paper() {
  auto rows = ParsePaperTable(BundledPaperTable());
  EXPECT_TRUE(rows.ok()) << rows.status().message();
  return rows.ok() ? *rows : std::vector<PaperRow>{};
}

// One run's counts as the results table's per_run entry.
Json RunJson(std::optional<long> seed, int run, long episodes, long success, long pc, long oc, double pso = 0) {
  eval::RunCounts c;
  c.run = run;
  c.episodes = episodes;
  c.success = success;
  c.pedestrian_collision = pc;
  c.obstacle_collision = oc;
  c.timeout = episodes - success - pc - oc;
  c.pso_sum = pso * episodes;
  c.pso_sumsq = 2 * pso * pso * episodes;  // per-episode sd = pso
  Json j = c.ToJson();
  j["seed"] = seed ? Json(*seed) : Json();
  return j;
}

Json Row(const std::string& policy, const std::string& layout, int peds, Json per_run) {
  return {{"policy", policy}, {"layout", layout}, {"pedestrians", peds}, {"per_run", per_run}, {"complete", true}};
}

Json TrainPolicy(const std::string& name, Json train, const std::string& profile = "") {
  if (!profile.empty()) train["env"] = {{"pedestrians", {{"profile", profile}}}};
  return {{"name", name}, {"train", train}};
}

// Our names and training of each of the paper's policies (as configs/paper/*.json write them).
Json SpecPolicy(const std::string& paper_policy, const std::string& profile = "") {
  if (paper_policy == "ROS-NAV") return {{"name", "ROS-NAV"}, {"baseline", "ros-nav"}};
  if (paper_policy == "SARL") return {{"name", "SARL"}, {"baseline", "sarl"}};
  const std::string ours = paper_policy.substr(3);  // "PI_T1" -> "T1"
  Json train = {{"env_steps", 200000}, {"seeds", {1}}};
  if (ours.size() == 2 && ours[0] == 'T') {
    train["set"] = ours;
  } else if (ours == "MESH-MARKET") {
    train["layouts"] = {"REAL-MARKET"};
  } else if (ours == "MESH-HOME") {
    train["layouts"] = {"REAL-HOME"};
  } else {
    train["layouts"] = {ours};
  }
  return TrainPolicy(ours, train, profile);
}

// The paper's table read back as our results: one experiment per table, one seed, 300 episodes per cell
// with the paper's rates as counts. `edit` may change a row's counts before it is stored.
std::vector<ExperimentData> PaperAsResults(
    const std::string& profile = "",
    const std::function<void(const PaperRow&, long& s, long& pc, long& oc)>& edit = nullptr) {
  std::map<std::string, ExperimentData> by_table;
  for (const PaperRow& r : Paper()) {
    if (r.policy == "SARL") continue;
    ExperimentData& e = by_table[r.table];
    if (e.id.empty()) {
      e.id = "exp-" + r.table;
      e.source = "hand-made";
      e.spec = {{"name", r.table == "circle" ? "Circle crossing" : "Table " + r.table + ": paper"},
                {"policies", Json::array()},
                {"evaluate", {{"runs", 3}, {"episodes", 100}}}};
      if (!profile.empty()) e.spec["evaluate"]["env"] = {{"pedestrians", {{"profile", profile}}}};
      // Circle crossing is CrowdNav's domain (its humans and 25 s limit) where the paper's task is meant.
      if (profile.empty() && r.table == "circle") {
        e.spec["evaluate"]["env"] = {{"pedestrians", {{"profile", "crowdnav"}}}, {"max_steps", 100}};
      }
      e.results = {{"rows", Json::array()}};
    }
    std::string ours = r.policy.rfind("PI_", 0) == 0 ? r.policy.substr(3) : r.policy;
    bool have = false;
    for (const auto& p : e.spec["policies"]) have = have || p["name"] == ours;
    if (!have) e.spec["policies"].push_back(SpecPolicy(r.policy, profile));
    auto count = [&](const char* m) {
      return r.values.count(m) ? std::lround(r.values.at(m) * 3.0) : 0L;
    };
    long s = count("S"), pc = count("PC"), oc = count("OC");
    if (!r.values.count("C")) pc = oc = 0;  // circle: S only
    if (s + pc + oc > 300) oc -= s + pc + oc - 300;  // rounding of the paper's halves
    if (edit) edit(r, s, pc, oc);
    const double pso = r.values.count("PSO") ? r.values.at("PSO") : 0.0;
    // Three runs of 100: the 300 outcomes (successes, pedestrian, obstacle collisions, timeouts) dealt in turn.
    long sk[3] = {0, 0, 0}, pk[3] = {0, 0, 0}, ok[3] = {0, 0, 0};
    for (long i = 0; i < 300; ++i) {
      if (i < s) ++sk[i % 3];
      else if (i < s + pc) ++pk[i % 3];
      else if (i < s + pc + oc) ++ok[i % 3];
    }
    Json runs = Json::array();
    for (int k = 0; k < 3; ++k) {
      runs.push_back(
          RunJson(r.policy == "ROS-NAV" ? std::nullopt : std::optional<long>(1), k, 100, sk[k], pk[k], ok[k], pso));
    }
    e.results["rows"].push_back(Row(ours, OurLayoutName(r.test), r.pedestrians, runs));
  }
  std::vector<ExperimentData> out;
  for (auto& [t, e] : by_table) {
    EXPECT_TRUE(CheckExperiment(e).ok()) << CheckExperiment(e).message();
    out.push_back(e);
  }
  return out;
}

const Json& Group(const Json& report, const std::string& profile) {
  for (const auto& g : report["profiles"]) {
    if (g["profile"] == profile) return g;
  }
  static const Json none;
  ADD_FAILURE() << "no profile " << profile;
  return none;
}

const Json& Metric(const Json& group, const std::string& table, const std::string& policy, const std::string& test,
                   int peds, const std::string& metric) {
  for (const auto& r : group["rows"]) {
    if (r["table"] == table && r["policy"] == policy && r["test"] == test && r["pedestrians"] == peds) {
      return r["metrics"][metric];
    }
  }
  static const Json none;
  ADD_FAILURE() << "no row " << table << " " << policy << " " << test << " " << peds;
  return none;
}

std::string ClaimVerdict(const Json& group, int n) { return group["claims"][n - 1]["verdict"]; }

TEST(ReportNames, MapOurNamesToThePapersBothWays) {
  EXPECT_EQ(PaperPolicyName("T1"), "PI_T1");
  EXPECT_EQ(PaperPolicyName("WALLS-B"), "PI_WALLS-B");
  EXPECT_EQ(PaperPolicyName("MESH-MARKET"), "PI_MESH-MARKET");
  EXPECT_EQ(PaperPolicyName("REAL-HOME"), "PI_MESH-HOME");
  EXPECT_EQ(PaperPolicyName("ROS-NAV"), "ROS-NAV");
  EXPECT_EQ(PaperPolicyName("ORCA"), "");
  EXPECT_EQ(PaperPolicyName("T1 (models/t1-tfa)"), "PI_T1");  // a note of where it came from
  EXPECT_EQ(PaperPolicyName("T1+PROC (models/t1-proc-tfa)"), "");
  EXPECT_EQ(PaperLayoutName("REAL-MARKET"), "MESH-MARKET");
  EXPECT_EQ(PaperLayoutName("WALLS-H"), "WALLS-H");
  EXPECT_EQ(OurLayoutName("MESH-HOME"), "REAL-HOME");
  EXPECT_EQ(TrainedOn({{"name", "T1"}, {"train", {{"set", "T1"}}}}), "WALLS-A+B+F");
  EXPECT_EQ(TrainedOn({{"name", "x"}, {"train", {{"layouts", {"WALLS-F", "WALLS-A", "WALLS-B"}}}}}), "WALLS-A+B+F");
  EXPECT_EQ(TrainedOn({{"name", "x"}, {"train", {{"layouts", {"REAL-HOME"}}}}}), "MESH-HOME");
  EXPECT_EQ(TrainedOn({{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}), "none");
  EXPECT_EQ(TrainedOn({{"name", "T1"}, {"model", "t1"}}), "model t1");
  EXPECT_EQ(ExperimentTable({{"name", "Table II: multi-layout"}}), "II");
  EXPECT_EQ(ExperimentTable({{"name", "Table IV: sweep"}}), "IV");
  EXPECT_EQ(ExperimentTable({{"name", "Table I: single"}}), "I");
  EXPECT_EQ(ExperimentTable({{"name", "Circle crossing (CrowdNav)"}}), "circle");
  EXPECT_EQ(ExperimentTable({{"name", "Tablet"}}), "");
  EXPECT_EQ(ExperimentTable({{"name", "Paper suite: Table III, real buildings"}}), "III");
  EXPECT_EQ(ExperimentTable({{"name", "Paper suite: T1 on every cell (Tables II-IV, circle)"}}), "");
  EXPECT_EQ(ExperimentTable({{"name", "Table IVa"}}), "");
}

TEST(ReportProfiles, AbsentMeansPaperAndMismatchesGetTheirOwnGroup) {
  const Json spec = {{"evaluate", {{"env", {{"pedestrians", {{"profile", "courteous"}}}}}}}};
  EXPECT_EQ(EvalProfile(Json::object()), "paper");
  EXPECT_EQ(EvalProfile(spec), "courteous");
  EXPECT_EQ(ProfileGroup(spec, {{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}), "courteous");
  EXPECT_EQ(ProfileGroup(spec, TrainPolicy("T1", {{"set", "T1"}})), "trained paper, evaluated courteous");
  EXPECT_EQ(ProfileGroup(spec, TrainPolicy("T1", {{"set", "T1"}}, "courteous")), "courteous");
  // An override beside the profile is another task: its figures form their own group.
  const Json contact = {{"evaluate", {{"env", {{"pedestrians", {{"profile", "paper"}, {"collision", "contact"}}}}}}}};
  EXPECT_EQ(EvalProfile(contact), R"(paper with env {"pedestrians":{"collision":"contact"}})");
  EXPECT_EQ(EvalProfile({{"evaluate", {{"env", {{"pedestrians", {{"profile", "paper"}}}}}}}}), "paper");
}

TEST(ReportIntervals, OneSeedIsTheWilsonIntervalOfThePooledEpisodes) {
  SeedCounts g{1, {}, 3};
  g.counts.episodes = 300;
  g.counts.success = 288;
  g.counts.timeout = 12;
  const Estimate e = EstimateMetric({g}, "S");
  const eval::Interval w = eval::WilsonInterval(288, 300);
  EXPECT_NEAR(e.mean, 96.0, 1e-9);
  EXPECT_NEAR(e.ci.lo, 100 * w.lo, 1e-9);
  EXPECT_NEAR(e.ci.hi, 100 * w.hi, 1e-9);
  EXPECT_EQ(e.episodes, 300);
  EXPECT_EQ(e.seeds, 1);
}

TEST(ReportIntervals, SpreadBetweenSeedsWidensTheInterval) {
  auto seed = [](long s, long success) {
    SeedCounts g{s, {}, 3};
    g.counts.episodes = 300;
    g.counts.success = success;
    g.counts.obstacle_collision = 300 - success;
    return g;
  };
  // Four seeds that agree: binomial noise only, the pooled Wilson interval over 1200 episodes.
  const Estimate agree = EstimateMetric({seed(1, 282), seed(2, 285), seed(3, 279), seed(4, 282)}, "S");
  const eval::Interval pooled = eval::WilsonInterval(1128, 1200);
  EXPECT_NEAR(agree.ci.lo, 100 * pooled.lo, 1e-9);
  EXPECT_NEAR(agree.ci.hi, 100 * pooled.hi, 1e-9);
  // Seeds far apart (one seed at 65 %, as T1 run 7 seed 1 on WALLS-B): a much wider interval that
  // still holds the seeds' mean, and an effective sample far below 1200 episodes.
  const Estimate spread = EstimateMetric({seed(1, 195), seed(2, 300), seed(3, 297), seed(4, 300)}, "S");
  EXPECT_NEAR(spread.mean, (195 + 300 + 297 + 300) / 12.0, 1e-9);
  EXPECT_GT(spread.ci.hi - spread.ci.lo, 3 * (agree.ci.hi - agree.ci.lo));
  EXPECT_LT(spread.n_eff, 200);
  EXPECT_LT(spread.ci.lo, spread.mean);
  EXPECT_GT(spread.ci.hi, spread.mean);
  // All successes: no spread at all, the Wilson interval of 1200 / 1200.
  const Estimate all = EstimateMetric({seed(1, 300), seed(2, 300)}, "S");
  EXPECT_EQ(all.ci.hi, 100.0);
  EXPECT_NEAR(all.ci.lo, 100 * eval::WilsonInterval(600, 600).lo, 1e-9);
}

TEST(ReportIntervals, ThePapersOwnIntervalAt300Episodes) {
  const eval::Interval i = PaperInterval("S", 96.0);
  const eval::Interval w = eval::WilsonInterval(288, 300);
  EXPECT_NEAR(i.lo, 100 * w.lo, 1e-9);
  EXPECT_NEAR(i.hi, 100 * w.hi, 1e-9);
  const eval::Interval full = PaperInterval("S", 100.0);  // never the degenerate [100, 100]
  EXPECT_EQ(full.hi, 100.0);
  EXPECT_NEAR(full.lo, 100 * eval::WilsonInterval(300, 300).lo, 1e-9);
  const eval::Interval pso = PaperInterval("PSO", 1.42, 2.0);  // our episodes spread more than 1.42
  EXPECT_NEAR(pso.hi - 1.42, 1.959963984540054 * 2.0 / std::sqrt(300.0), 1e-9);
  const eval::Interval narrow = PaperInterval("PSO", 1.42, 0.01);  // ours hardly spread: sd = the mean
  EXPECT_NEAR(narrow.hi - 1.42, 1.959963984540054 * 1.42 / std::sqrt(300.0), 1e-9);
}

TEST(ReportVerdicts, ReproducedBetterWorseByTheMetricsDirection) {
  const eval::Interval paper{93.1, 97.7};
  EXPECT_EQ(CellVerdict("S", {90.0, 93.2}, paper), "reproduced");  // touches the paper's interval
  EXPECT_EQ(CellVerdict("S", {98.0, 99.5}, paper), "better");
  EXPECT_EQ(CellVerdict("S", {80.0, 90.0}, paper), "worse");
  EXPECT_EQ(CellVerdict("TO", {98.0, 99.5}, paper), "worse");  // more timeouts is worse
  EXPECT_EQ(CellVerdict("PSO", {0.0, 0.1}, {1.2, 1.6}), "better");
}

TEST(ReportLedger, ThePapersOwnTableReproducesEveryCellAndEveryClaimHolds) {
  const Json report = BuildReport(Paper(), PaperAsResults());
  const Json& g = Group(report, "paper");
  EXPECT_EQ(g["cells"]["worse"], 0) << g["cells"].dump();
  EXPECT_EQ(g["cells"]["better"], 0) << g["cells"].dump();
  EXPECT_EQ(g["cells"]["missing"], 1) << "SARL only";
  for (int n = 1; n <= 5; ++n) EXPECT_EQ(ClaimVerdict(g, n), "holds") << g["claims"][n - 1].dump(2);
  EXPECT_EQ(Metric(g, "circle", "SARL", "CIRCLE", 5, "S")["verdict"], "missing");
  // Table II's T1 row comes from the Table II experiment, Table IV's from Table IV's (93.5 vs 98 on WALLS-I/4).
  EXPECT_NEAR(Metric(g, "II", "PI_T1", "WALLS-I", 4, "S")["mean"].get<double>(), 93.67, 0.01);
  EXPECT_NEAR(Metric(g, "IV", "PI_T1", "WALLS-I", 4, "S")["mean"].get<double>(), 98.0, 0.01);
  // REAL-HOME (ours) is the paper's MESH-HOME.
  EXPECT_NEAR(Metric(g, "III", "PI_MESH-HOME", "MESH-HOME", 6, "S")["mean"].get<double>(), 84.0, 0.01);
  // Nothing ran under any other profile.
  EXPECT_EQ(report["profiles"].size(), 1u);
}

TEST(ReportLedger, NothingRunIsMissingAndNotYetRun) {
  const Json report = BuildReport(Paper(), {});
  const Json& g = Group(report, "paper");
  EXPECT_EQ(g["cells"]["reproduced"], 0);
  EXPECT_GT(g["cells"]["missing"], 200);
  for (int n = 1; n <= 5; ++n) EXPECT_EQ(ClaimVerdict(g, n), "not yet run");
  const std::string md = RenderMarkdown(report);
  EXPECT_NE(md.find("No experiment was given"), std::string::npos);
  EXPECT_NE(md.find("**Claim 3: not yet run.**"), std::string::npos);
}

TEST(ReportLedger, BetterWorseAndFailingClaims) {
  // T1 collides far more on WALLS-H (claims 1, 2 fail there), ROS-NAV never times out at 16 pedestrians
  // (claim 3's growth test fails), T1 on CIRCLE at 90 % (claim 5 fails), REAL-MARKET's T1 better than paper.
  const auto edit = [](const PaperRow& r, long& s, long& pc, long& oc) {
    if (r.policy == "PI_T1" && r.test == "WALLS-H") {
      s = 210;  // 70 %
      pc = 60;
      oc = 30;
    }
    if (r.policy == "ROS-NAV" && r.test == "WALLS-I" && r.pedestrians == 16) {
      s = 290;
      pc = 5;
      oc = 5;
    }
    if (r.policy == "PI_T1" && r.test == "CIRCLE") s = 270;
    if (r.policy == "PI_T1" && r.test == "MESH-MARKET") {
      s = 297;
      pc = 3;
      oc = 0;
    }
  };
  const Json report = BuildReport(Paper(), PaperAsResults("", edit));
  const Json& g = Group(report, "paper");
  EXPECT_EQ(Metric(g, "II", "PI_T1", "WALLS-H", 6, "S")["verdict"], "worse");
  EXPECT_EQ(Metric(g, "II", "PI_T1", "WALLS-H", 6, "C")["verdict"], "worse");
  EXPECT_EQ(Metric(g, "IV", "ROS-NAV", "WALLS-I", 16, "TO")["verdict"], "better");
  EXPECT_EQ(Metric(g, "III", "PI_T1", "MESH-MARKET", 6, "S")["verdict"], "better");
  EXPECT_EQ(Metric(g, "III", "PI_T1", "MESH-MARKET", 6, "PC")["verdict"], "better");
  EXPECT_EQ(Metric(g, "circle", "PI_T1", "CIRCLE", 5, "S")["verdict"], "worse");
  EXPECT_EQ(ClaimVerdict(g, 1), "does not hold");
  EXPECT_EQ(ClaimVerdict(g, 2), "does not hold");
  EXPECT_EQ(ClaimVerdict(g, 3), "does not hold");
  EXPECT_EQ(ClaimVerdict(g, 4), "does not hold");  // T1 on Table III's WALLS-H is 70 % too
  EXPECT_EQ(ClaimVerdict(g, 5), "does not hold");
  // The failing condition of claim 3 is the timeout growth, and it says which numbers decided it.
  const Json& c3 = g["claims"][2]["conditions"];
  EXPECT_EQ(c3[0]["result"], "holds");
  EXPECT_EQ(c3[2]["result"], "fails");
  EXPECT_NE(c3[2]["numbers"].get<std::string>().find("ROS-NAV TO on WALLS-I (16, Table IV): 0.0 [0.0, 1.3]"), std::string::npos)
      << c3[2]["numbers"];
}

TEST(ReportLedger, ProfilesAreSeparateLedgersAndPartialDataIsNotYetRun) {
  // Under the courteous profile only Table IV ran, and only ROS-NAV: claim 3 cannot be judged.
  std::vector<ExperimentData> courteous;
  for (auto& e : PaperAsResults("courteous")) {
    if (e.id != "exp-IV") continue;
    Json rows = Json::array();
    for (const auto& r : e.results["rows"]) {
      if (r["policy"] == "ROS-NAV") rows.push_back(r);
    }
    e.results["rows"] = rows;
    e.id = "exp-courteous";
    courteous.push_back(e);
  }
  auto all = PaperAsResults();
  all.insert(all.end(), courteous.begin(), courteous.end());
  const Json report = BuildReport(Paper(), all);
  ASSERT_EQ(report["profiles"].size(), 2u);
  EXPECT_EQ(report["profiles"][0]["profile"], "paper");
  EXPECT_EQ(report["profiles"][1]["profile"], "courteous");
  const Json& c = Group(report, "courteous");
  EXPECT_EQ(ClaimVerdict(c, 3), "not yet run");
  EXPECT_EQ(Metric(c, "IV", "ROS-NAV", "WALLS-I", 16, "TO")["verdict"], "reproduced");
  EXPECT_EQ(Metric(c, "IV", "PI_T1", "WALLS-I", 16, "S")["verdict"], "missing");
  EXPECT_EQ(ClaimVerdict(Group(report, "paper"), 3), "holds");
  const std::string md = RenderMarkdown(report);
  EXPECT_LT(md.find("## Pedestrian profile: paper"), md.find("## Pedestrian profile: courteous"));
}

// The experiment specs that will run (configs/paper/*.json), with made-up counts for every cell they
// evaluate: together they must fill every cell of the paper's tables but SARL's under the paper profile,
// and T1's and ROS-NAV's under the courteous one. This checks the name mapping against the real specs.
TEST(ReportLedger, ThePaperSuiteSpecsFillEveryPaperCell) {
  const char* root = std::getenv("SOCNAV_ROOT");
  const std::filesystem::path dir = std::filesystem::path(root ? root : ".") / "configs" / "paper";
  std::vector<ExperimentData> experiments;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    ExperimentData e;
    e.id = entry.path().stem().string();
    std::ifstream f(entry.path());
    e.spec = Json::parse(f);
    AnnotateModels((std::filesystem::path(root ? root : ".") / "models").string(), &e.spec);  // as the daemon does
    e.results = {{"rows", Json::array()}};
    for (const auto& p : e.spec["policies"]) {
      const bool untrained = p.contains("baseline") || p.contains("model");  // one group of episodes, no seed
      const Json seeds = untrained ? Json::array({nullptr}) : p["train"].value("seeds", Json::array({1}));
      for (const auto& [layout, counts] : e.spec["evaluate"]["layouts"].items()) {
        for (const auto& n : counts.is_array() ? counts : Json::array({counts})) {
          Json runs = Json::array();
          for (const auto& seed : seeds) {
            for (int r = 0; r < 3; ++r) {
              runs.push_back(RunJson(seed.is_null() ? std::nullopt : std::optional<long>(seed.get<long>()), r, 100,
                                     90, 5, 3, 1.0));
            }
          }
          e.results["rows"].push_back(Row(p["name"], layout, n.get<int>(), runs));
        }
      }
    }
    ASSERT_TRUE(CheckExperiment(e).ok()) << CheckExperiment(e).message();
    experiments.push_back(std::move(e));
  }
  ASSERT_GE(experiments.size(), 4u) << dir;
  const Json report = BuildReport(Paper(), experiments);
  const Json& paper = Group(report, "paper");
  for (const auto& r : paper["rows"]) {
    if (r["policy"] == "SARL") {
      EXPECT_TRUE(r["ours"].is_null());
      continue;
    }
    EXPECT_FALSE(r["ours"].is_null()) << "no experiment of configs/paper fills " << r["table"] << " " << r["policy"]
                                      << " " << r["test"] << " " << r["pedestrians"];
  }
  EXPECT_EQ(paper["cells"]["missing"], 1) << "SARL only";
  const Json& courteous = Group(report, "courteous");
  for (const auto& r : courteous["rows"]) {
    const bool t1_or_ros = r["policy"] == "PI_T1" || r["policy"] == "ROS-NAV";
    EXPECT_EQ(!r["ours"].is_null(), t1_or_ros) << r["table"] << " " << r["policy"] << " " << r["test"];
  }
  // WALLS-C (validation) is in no paper table: listed apart.
  bool walls_c = false;
  for (const auto& o : paper["other_figures"]) walls_c = walls_c || o["layout"] == "WALLS-C";
  EXPECT_TRUE(walls_c);
}

// The paper's circle crossing is CrowdNav's domain: an exported T1 model evaluated there fills PI_T1's cell
// (what it was trained on comes from the model's info); CIRCLE under the paper's own pedestrians does not.
TEST(ReportLedger, CircleCrossingIsJudgedInCrowdNavsDomain) {
  auto circle = [](const std::string& id, Json env) {
    ExperimentData e;
    e.id = id;
    e.source = "hand-made";
    e.spec = {{"name", "Circle crossing: " + id},
              {"policies", {{{"name", "T1"}, {"model", "t1"},
                             {"model_info", {{"layouts", {"WALLS-A", "WALLS-B", "WALLS-F"}}, {"profile", "paper"}}}}}},
              {"evaluate", {{"runs", 3}, {"episodes", 100}, {"env", env}}}};
    Json runs = Json::array();
    for (int k = 0; k < 3; ++k) runs.push_back(RunJson(std::nullopt, k, 100, id == "crowdnav" ? 99 : 40, 1, 0));
    e.results = {{"rows", {Row("T1", "CIRCLE", 5, runs)}}};
    EXPECT_TRUE(CheckExperiment(e).ok()) << CheckExperiment(e).message();
    return e;
  };
  const Json report = BuildReport(
      Paper(), {circle("crowdnav", {{"pedestrians", {{"profile", "crowdnav"}}}, {"max_steps", 100}}),
                circle("paper-peds", {{"pedestrians", {{"profile", "paper"}}}})});
  const Json& g = Group(report, "paper");
  const Json& s = Metric(g, "circle", "PI_T1", "CIRCLE", 5, "S");
  EXPECT_NEAR(s["mean"].get<double>(), 99.0, 1e-9) << s.dump();
  EXPECT_EQ(ClaimVerdict(g, 5), "holds") << g["claims"][4].dump(2);
  const Json& other = Group(report, "paper pedestrians on CIRCLE (not CrowdNav's domain)");
  EXPECT_NEAR(Metric(other, "circle", "PI_T1", "CIRCLE", 5, "S")["mean"].get<double>(), 40.0, 1e-9);
  // Without the model's info its training is unknown, and it fills no paper cell.
  ExperimentData bare = circle("crowdnav", {{"pedestrians", {{"profile", "crowdnav"}}}, {"max_steps", 100}});
  bare.spec["policies"][0].erase("model_info");
  const Json unknown = BuildReport(Paper(), {bare});
  EXPECT_EQ(Metric(Group(unknown, "paper"), "circle", "PI_T1", "CIRCLE", 5, "S")["verdict"], "missing");
}

TEST(ReportLedger, APolicyTrainedElsewhereIsNotThePapersPolicy) {
  // A "T1" trained on WALLS-A alone does not stand for PI_T1; its figures are listed apart.
  ExperimentData e;
  e.id = "exp-1";
  e.spec = {{"name", "Table II: wrong T1"},
            {"policies", {TrainPolicy("T1", {{"layouts", {"WALLS-A"}}, {"seeds", {1}}})}}};
  e.results = {{"rows", {Row("T1", "WALLS-H", 6, {RunJson(1, 0, 100, 96, 4, 0)})}}};
  ASSERT_TRUE(CheckExperiment(e).ok());
  const Json report = BuildReport(Paper(), {e});
  const Json& g = Group(report, "paper");
  EXPECT_EQ(Metric(g, "II", "PI_T1", "WALLS-H", 6, "S")["verdict"], "missing");
  ASSERT_EQ(g["other_figures"].size(), 1u);
  EXPECT_EQ(g["other_figures"][0]["trained_on"], "WALLS-A");
}

TEST(ReportLedger, ABaselineJoinsTheLedgerOfAPolicyTrainedUnderAnotherProfile) {
  // contact.json's shape: an exported T1 trained under the paper's pedestrians and ROS-NAV, both evaluated
  // with contact collisions. The T1 group is "trained paper, evaluated ..."; ROS-NAV, trained nowhere,
  // belongs to it as well, so that claim 3 compares the two there.
  ExperimentData e;
  e.id = "exp-1";
  e.source = "hand-made";
  e.spec = {{"name", "Contact collisions"},
            {"policies", {{{"name", "T1 (models/t1-tfa)"}, {"model", "t1-tfa"},
                           {"model_info", {{"layouts", {"WALLS-A", "WALLS-B", "WALLS-F"}}, {"profile", "paper"}}}},
                          {{"name", "ROS-NAV"}, {"baseline", "ros-nav"}}}},
            {"evaluate", {{"runs", 1}, {"episodes", 300},
                          {"env", {{"pedestrians", {{"profile", "paper"}, {"collision", "contact"}}}}}}}};
  auto rows = Json::array();
  for (int peds : {4, 12, 16}) {
    rows.push_back(Row("T1 (models/t1-tfa)", "WALLS-I", peds, {RunJson(std::nullopt, 0, 300, 90, 20, 0)}));
    rows.push_back(Row("ROS-NAV", "WALLS-I", peds, {RunJson(std::nullopt, 0, 300, 150, 140, 0)}));
  }
  e.results = {{"rows", rows}};
  ASSERT_TRUE(CheckExperiment(e).ok()) << CheckExperiment(e).message();
  const Json report = BuildReport(Paper(), {e});
  const std::string contact = R"(paper with env {"pedestrians":{"collision":"contact"}})";
  const Json& trained = Group(report, "trained paper, evaluated " + contact);
  EXPECT_NEAR(Metric(trained, "IV", "PI_T1", "WALLS-I", 16, "S")["mean"].get<double>(), 30.0, 1e-9);
  EXPECT_NEAR(Metric(trained, "IV", "ROS-NAV", "WALLS-I", 16, "S")["mean"].get<double>(), 50.0, 1e-9);
  // T1 below ROS-NAV at 12 and 16 pedestrians: measured, and the claim fails.
  EXPECT_EQ(ClaimVerdict(trained, 3), "does not hold") << trained["claims"][2].dump(2);
  // ROS-NAV keeps its own group too, where T1 is not.
  const Json& own = Group(report, contact);
  EXPECT_NEAR(Metric(own, "IV", "ROS-NAV", "WALLS-I", 16, "S")["mean"].get<double>(), 50.0, 1e-9);
  EXPECT_EQ(Metric(own, "IV", "PI_T1", "WALLS-I", 16, "S")["verdict"], "missing");
}

TEST(ReportInput, BadInputIsNamed) {
  EXPECT_FALSE(ParsePaperTable("table,policy\nI,x\n").ok());
  auto bad = ParsePaperTable("table,policy,trained_on,test,pedestrians,S\nI,PI_T1,x,WALLS-H,six,90\n");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("line 2: pedestrians \"six\""), std::string::npos) << bad.status().message();
  ExperimentData e;
  e.id = "exp-9";
  e.spec = {{"policies", {{{"name", "T1"}}}}};
  e.results = {{"rows", {{{"policy", "T1"}, {"layout", "WALLS-H"}, {"pedestrians", 6}}}}};
  Status s = CheckExperiment(e);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("experiment exp-9: results.rows[0].per_run: required"), std::string::npos) << s.message();
  e.results["rows"][0]["per_run"] = {RunJson(1, 0, 10, 5, 1, 1)};
  e.results["rows"][0]["per_run"][0]["success"] = 9;  // 9 + 1 + 1 + 3 != 10
  s = CheckExperiment(e);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("per_run[0]"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace socnav::server::report
