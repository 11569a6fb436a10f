#include "core/eval/stats.h"

#include <gtest/gtest.h>

namespace socnav::eval {
namespace {

// Reference Wilson intervals (z = 1.96): 5/10 is the textbook example [0.2366, 0.7634].
TEST(WilsonInterval, MatchesTextbookValues) {
  Interval i = WilsonInterval(5, 10);
  EXPECT_NEAR(i.lo, 0.236593, 1e-6);
  EXPECT_NEAR(i.hi, 0.763407, 1e-6);
  i = WilsonInterval(96, 100);
  EXPECT_NEAR(i.lo, 0.901629, 1e-6);
  EXPECT_NEAR(i.hi, 0.984337, 1e-6);
  i = WilsonInterval(0, 10);  // never the degenerate [0, 0] of the normal interval
  EXPECT_EQ(i.lo, 0.0);
  EXPECT_NEAR(i.hi, 0.277533, 1e-6);
  i = WilsonInterval(10, 10);
  EXPECT_NEAR(i.lo, 0.722467, 1e-6);
  EXPECT_EQ(i.hi, 1.0);
  i = WilsonInterval(0, 0);
  EXPECT_EQ(i.lo, 0.0);
  EXPECT_EQ(i.hi, 1.0);
}

RunCounts MakeRun(int run, long s, long pc, long oc, long to, std::vector<double> pso, double path, double time) {
  RunCounts r;
  r.run = run;
  r.success = s;
  r.pedestrian_collision = pc;
  r.obstacle_collision = oc;
  r.timeout = to;
  r.episodes = s + pc + oc + to;
  for (double p : pso) {
    r.pso_sum += p;
    r.pso_sumsq += p * p;
  }
  r.path_length_sum = path;
  r.time_to_goal_sum = time;
  return r;
}

// Three runs of 4 episodes written out by hand:
//   run 0: S S S PC   PSO 1 2 0 4    run 1: S S OC TO   PSO 0 0 3 1    run 2: S S S S   PSO 2 2 2 2
TEST(Summarize, PoolsHandMadeRuns) {
  std::vector<RunCounts> runs = {MakeRun(0, 3, 1, 0, 0, {1, 2, 0, 4}, 30.0, 40.0),
                                 MakeRun(1, 2, 0, 1, 1, {0, 0, 3, 1}, 20.0, 22.0),
                                 MakeRun(2, 4, 0, 0, 0, {2, 2, 2, 2}, 48.0, 50.0)};
  CellSummary s = Summarize(runs);
  EXPECT_EQ(s.runs, 3);
  EXPECT_EQ(s.episodes, 12);
  EXPECT_DOUBLE_EQ(s.S, 100.0 * 9 / 12);
  EXPECT_DOUBLE_EQ(s.C, 100.0 * 2 / 12);
  EXPECT_DOUBLE_EQ(s.PC, 100.0 * 1 / 12);
  EXPECT_DOUBLE_EQ(s.OC, 100.0 * 1 / 12);
  EXPECT_DOUBLE_EQ(s.TO, 100.0 * 1 / 12);
  EXPECT_NEAR(s.S + s.C + s.TO, 100.0, 1e-12);
  // PSO: 19 cm over 12 episodes; sample variance (sum x^2 - n mean^2) / (n - 1) = (47 - 19^2/12) / 11.
  EXPECT_DOUBLE_EQ(s.PSO, 19.0 / 12);
  const double sd = std::sqrt((47.0 - 19.0 * 19.0 / 12.0) / 11.0);
  EXPECT_NEAR(s.PSO_ci.lo, 19.0 / 12 - 1.959963984540054 * sd / std::sqrt(12.0), 1e-12);
  EXPECT_NEAR(s.PSO_ci.hi, 19.0 / 12 + 1.959963984540054 * sd / std::sqrt(12.0), 1e-12);
  // Path length and time over the 9 successes only.
  EXPECT_DOUBLE_EQ(s.path_length, 98.0 / 9);
  EXPECT_DOUBLE_EQ(s.time_to_goal, 112.0 / 9);
  Interval w = WilsonInterval(9, 12);
  EXPECT_DOUBLE_EQ(s.S_ci.lo, 100.0 * w.lo);
  EXPECT_DOUBLE_EQ(s.S_ci.hi, 100.0 * w.hi);
  ASSERT_EQ(s.S_runs.size(), 3u);
  EXPECT_DOUBLE_EQ(s.S_runs[0], 75.0);
  EXPECT_DOUBLE_EQ(s.S_runs[1], 50.0);
  EXPECT_DOUBLE_EQ(s.S_runs[2], 100.0);
  EXPECT_NEAR(s.S_run_std, 25.0, 1e-12);  // std of {75, 50, 100}
}

TEST(Summarize, JsonRoundTripAndPaperExample) {
  // docs/jobs.md's example: 96 successes of 100 on WALLS-H.
  nlohmann::json runs = nlohmann::json::parse(R"([{"run": 0, "episodes": 100, "success": 96,
      "pedestrian_collision": 3, "obstacle_collision": 1, "timeout": 0, "pso_sum": 142.0, "pso_sumsq": 400.0,
      "path_length_sum": 1400.0, "time_to_goal_sum": 1800.0}])");
  auto s = SummarizeJson(runs);
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_DOUBLE_EQ(s->S, 96.0);
  EXPECT_DOUBLE_EQ(s->PSO, 1.42);
  EXPECT_NEAR(s->path_length, 1400.0 / 96, 1e-12);
  nlohmann::json j = s->ToJson();
  EXPECT_NEAR(j["S_ci"][0].get<double>(), 90.16293, 1e-4);
  EXPECT_NEAR(j["S_ci"][1].get<double>(), 98.43367, 1e-4);
  auto back = RunCounts::FromJson(RunCounts::FromJson(runs[0])->ToJson());
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->success, 96);
}

TEST(RunCounts, RejectsBadInput) {
  auto bad = nlohmann::json::parse(R"({"episodes": 10, "success": 5, "pedestrian_collision": 0,
      "obstacle_collision": 0, "timeout": 0, "pso_sum": 0, "pso_sumsq": 0, "path_length_sum": 0,
      "time_to_goal_sum": 0})");
  auto r = RunCounts::FromJson(bad, "rows[0].runs[1]");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("rows[0].runs[1]"), std::string::npos);
  bad["timeout"] = 5;
  EXPECT_TRUE(RunCounts::FromJson(bad).ok());
  bad["colour"] = 1;
  r = RunCounts::FromJson(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("colour"), std::string::npos);
  bad.erase("colour");
  bad["success"] = -1;
  EXPECT_FALSE(RunCounts::FromJson(bad).ok());
}


TEST(LayoutDistribution, QuantilesAndTheWorstDecileOfLayouts) {
  std::vector<double> s;
  for (int i = 10; i >= 0; --i) s.push_back(10.0 * i);  // 100, 90, ..., 0 (unsorted on purpose)
  const nlohmann::json d = LayoutDistribution(s);
  EXPECT_EQ(d["layouts"], 11);
  EXPECT_DOUBLE_EQ(d["median"].get<double>(), 50.0);
  EXPECT_DOUBLE_EQ(d["q25"].get<double>(), 25.0);
  EXPECT_DOUBLE_EQ(d["q75"].get<double>(), 75.0);
  EXPECT_DOUBLE_EQ(d["p10"].get<double>(), 10.0);
  EXPECT_DOUBLE_EQ(d["worst_decile_mean"].get<double>(), 0.0);  // the lowest tenth of 11 layouts: one
  EXPECT_DOUBLE_EQ(d["mean"].get<double>(), 50.0);
  EXPECT_DOUBLE_EQ(d["min"].get<double>(), 0.0);
  s.insert(s.end(), {5.0, 15.0, 25.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0});  // 20 layouts: the lowest two
  EXPECT_DOUBLE_EQ(LayoutDistribution(s)["worst_decile_mean"].get<double>(), 2.5);
  EXPECT_TRUE(LayoutDistribution({})["median"].is_null());
}

}  // namespace
}  // namespace socnav::eval
