#include "core/eval/eval_job.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/env/nav_env.h"
#include "core/eval/episode_seeds.h"
#include "core/eval/policy.h"

namespace socnav::eval {
namespace {

class TestSink : public JobSink {
 public:
  explicit TestSink(const std::string& name) : dir_(::testing::TempDir() + "/socnav_eval_test_" + name) {
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void Progress(double, const std::string&) override {}
  Status Metrics(const nlohmann::json&) override { return Status::Ok(); }
  Status Artifact(const std::string& name, const std::string& path) override {
    artifacts[name] = path;
    return std::filesystem::exists(path) ? Status::Ok() : Status::Error("missing " + path);
  }
  void Log(const std::string&) override {}
  bool StopRequested() override { return stop; }
  std::string WorkDir() override { return dir_; }
  std::map<std::string, std::string> artifacts;
  bool stop = false;

 private:
  std::string dir_;
};

// Drives towards the next waypoint of the global path: succeeds in an empty corridor.
class FollowPath : public Policy {
 public:
  std::string Name() const override { return "follow-path"; }
  env::Action Act(const env::NavEnv& env) override {
    const auto& path = env.Path();
    const geom::Vec2 target = path[std::min<size_t>(env.NextWaypoint() + 1, path.size() - 1)];
    const geom::Vec2 d = target - env.RobotPosition();
    const double err = geom::WrapAngle(std::atan2(d.y(), d.x()) - env.RobotHeading());
    return {std::abs(err) < 0.6 ? 0.8 : 0.0, std::clamp(2.0 * err, -0.5, 0.5)};
  }
};

class StandStill : public Policy {
 public:
  std::string Name() const override { return "stand-still"; }
  env::Action Act(const env::NavEnv&) override { return {0.0, 0.0}; }
};

void RegisterTestBaselines() {
  RegisterBaseline("follow-path", [](const nlohmann::json&) -> Result<std::unique_ptr<Policy>> {
    return std::unique_ptr<Policy>(std::make_unique<FollowPath>());
  });
  RegisterBaseline("stand-still", [](const nlohmann::json&) -> Result<std::unique_ptr<Policy>> {
    return std::unique_ptr<Policy>(std::make_unique<StandStill>());
  });
}

nlohmann::json Spec(const std::string& baseline) {
  return {{"kind", "eval"},
          {"name", baseline},
          {"seed", 3},
          {"policy", {{"type", "baseline"}, {"name", baseline}}},
          {"cells", {{{"layout", "WALLS-A"}, {"pedestrians", 0}}}},
          {"runs", 2},
          {"episodes", 4},
          {"record", 1},
          {"env", {{"max_steps", 200}}}};
}

TEST(EvalJob, CountsOutcomesPerRunAndSummarises) {
  RegisterTestBaselines();
  TestSink sink("follow");
  auto result = RunEvalJob(Spec("follow-path"), sink);
  ASSERT_TRUE(result.ok()) << result.status().message();
  const auto& row = (*result)["rows"][0];
  EXPECT_EQ(row["layout"], "WALLS-A");
  EXPECT_EQ(row["pedestrians"], 0);
  ASSERT_EQ(row["runs"].size(), 2u);
  long successes = 0;
  for (const auto& run : row["runs"]) {
    EXPECT_EQ(run["episodes"], 4);
    EXPECT_EQ(run["success"].get<long>() + run["pedestrian_collision"].get<long>() +
                  run["obstacle_collision"].get<long>() + run["timeout"].get<long>(),
              4);
    successes += run["success"].get<long>();
  }
  // The path follower drives an empty corridor to the goal.
  EXPECT_GE(successes, 7);
  EXPECT_DOUBLE_EQ(row["summary"]["S"].get<double>(), 100.0 * successes / 8);
  EXPECT_GT(row["summary"]["path_length"].get<double>(), 5.0);
  ASSERT_EQ(row["recorded"].size(), 1u);
  const std::string name = row["recorded"][0];
  ASSERT_TRUE(sink.artifacts.count(name)) << name;
  std::ifstream in(sink.artifacts[name]);
  nlohmann::json episode = nlohmann::json::parse(in);
  EXPECT_EQ(episode["format"], "socnav-episode/1");
  EXPECT_FALSE(episode["frames"].empty());
  EXPECT_TRUE(sink.artifacts.count("result.json"));
}

TEST(EvalJob, EveryPolicyMeetsTheSameEpisodes) {
  RegisterTestBaselines();
  TestSink a("same_a"), b("same_b");
  auto ra = RunEvalJob(Spec("follow-path"), a);
  auto rb = RunEvalJob(Spec("stand-still"), b);
  ASSERT_TRUE(ra.ok() && rb.ok());
  std::ifstream fa(a.artifacts[(*ra)["rows"][0]["recorded"][0]]), fb(b.artifacts[(*rb)["rows"][0]["recorded"][0]]);
  nlohmann::json ea = nlohmann::json::parse(fa), eb = nlohmann::json::parse(fb);
  EXPECT_EQ(ea["seed"], eb["seed"]);
  EXPECT_EQ(ea["goal"], eb["goal"]);
  EXPECT_EQ(ea["frames"][0]["robot"], eb["frames"][0]["robot"]);
  // Standing still times out every episode.
  for (const auto& run : (*rb)["rows"][0]["runs"]) EXPECT_EQ(run["timeout"], 4);
  // Seeds depend on the cell, run and episode, never the policy.
  EXPECT_NE(EpisodeSeed(3, "WALLS-A", 0, 0, 0), EpisodeSeed(3, "WALLS-A", 0, 1, 0));
  EXPECT_NE(EpisodeSeed(3, "WALLS-A", 0, 0, 0), EpisodeSeed(3, "WALLS-B", 0, 0, 0));
  EXPECT_EQ(EpisodeSeed(3, "WALLS-A", 0, 0, 0), EpisodeSeed(3, "WALLS-A", 0, 0, 0));
}

// FLAT-500001's six pedestrian start areas hold one pedestrian each, and a pedestrian must start 1.5 m from the
// robot: at 6 pedestrians some robot starts leave too few areas free. Those episodes are drawn again, counted,
// and the cell completes with every episode; every policy meets the same redrawn episodes.
TEST(EvalJob, RedrawsEpisodesThatCannotBeSetUp) {
  RegisterTestBaselines();
  nlohmann::json spec = Spec("stand-still");
  spec["cells"] = {{{"layout", "FLAT-500001"}, {"pedestrians", 6}}};
  spec["runs"] = 1;
  spec["episodes"] = 30;
  spec["record"] = 0;
  spec["env"] = {{"max_steps", 2}};
  TestSink a("redraw_a"), b("redraw_b");
  auto ra = RunEvalJob(spec, a);
  ASSERT_TRUE(ra.ok()) << ra.status().message();
  const auto& row = (*ra)["rows"][0];
  EXPECT_GT(row["redrawn"].get<long>(), 0);
  EXPECT_EQ(row["runs"][0]["episodes"], 30);
  spec["policy"]["name"] = "follow-path";
  auto rb = RunEvalJob(spec, b);
  ASSERT_TRUE(rb.ok()) << rb.status().message();
  EXPECT_EQ((*rb)["rows"][0]["redrawn"], row["redrawn"]);
  // episodes.csv names the seed each episode ran from: the same for both policies, and for a redrawn episode
  // not the protocol's first seed.
  auto Seeds = [](const std::string& path) {
    std::ifstream in(path);
    std::string line;
    std::vector<std::string> seeds;
    std::getline(in, line);
    while (std::getline(in, line)) {
      size_t p = 0;
      for (int field = 0; field < 4; ++field) p = line.find(',', p) + 1;
      seeds.push_back(line.substr(p, line.find(',', p) - p));
    }
    return seeds;
  };
  const std::vector<std::string> sa = Seeds(a.artifacts["episodes.csv"]), sb = Seeds(b.artifacts["episodes.csv"]);
  ASSERT_EQ(sa.size(), 30u);
  EXPECT_EQ(sa, sb);
  int moved = 0;
  for (int k = 0; k < 30; ++k) moved += sa[k] != std::to_string(EpisodeSeed(3, "FLAT-500001", 6, 0, k));
  EXPECT_GT(moved, 0);
  EXPECT_LE(moved, row["redrawn"].get<long>());
}

TEST(EvalJob, BadSpecsNameTheField) {
  RegisterTestBaselines();
  nlohmann::json spec = Spec("follow-path");
  spec["episodez"] = 3;
  Status s = ValidateEvalJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("episodez"), std::string::npos) << s.message();
  spec = Spec("follow-path");
  spec["cells"][0]["layout"] = "WALLS-Z";
  s = ValidateEvalJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("cells[0].layout"), std::string::npos) << s.message();
  spec = Spec("no-such-baseline");
  s = ValidateEvalJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("follow-path"), std::string::npos) << s.message();  // lists what is registered
  spec = Spec("follow-path");
  spec["policy"] = {{"type", "sac"}, {"path", "/nonexistent/policy.json"}};
  s = ValidateEvalJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("policy.path"), std::string::npos) << s.message();
  EXPECT_TRUE(ValidateEvalJob(Spec("follow-path")).ok());
}

TEST(EvalJob, StopsWhenAsked) {
  RegisterTestBaselines();
  TestSink sink("stop");
  sink.stop = true;
  auto r = RunEvalJob(Spec("follow-path"), sink);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message().rfind("stopped", 0), 0u);
}

}  // namespace
}  // namespace socnav::eval
