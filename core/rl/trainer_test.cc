#include "core/rl/trainer.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "core/env/nav_env.h"
#include "core/eval/policy.h"
#include "core/layout/layout.h"
#include "core/rl/train_job.h"

namespace socnav::rl {
namespace {

// Files under a temp folder; StopRequested() turns true on its (stop_after + 1)-th call.
class TestSink : public JobSink {
 public:
  explicit TestSink(std::string dir, bool verbose = false) : dir_(std::move(dir)), verbose_(verbose) {
    std::filesystem::create_directories(dir_);
  }
  void Progress(double fraction, const std::string& message) override {
    if (verbose_) std::printf("[%3.0f%%] %s\n", 100 * fraction, message.c_str());
  }
  Status Metrics(const nlohmann::json& batch) override {
    for (const auto& p : batch) metrics.push_back(p);
    return Status::Ok();
  }
  Status Artifact(const std::string& name, const std::string& path) override {
    artifacts.push_back(name);
    return std::filesystem::exists(path) ? Status::Ok() : Status::Error("no file " + path);
  }
  void Log(const std::string& line) override {
    if (verbose_) std::printf("%s\n", line.c_str());
  }
  bool StopRequested() override { return stop_after >= 0 && ++calls > stop_after; }
  std::string WorkDir() override { return dir_; }

  long stop_after = -1;
  long calls = 0;
  std::vector<nlohmann::json> metrics;
  std::vector<std::string> artifacts;

 private:
  std::string dir_;
  bool verbose_;
};

std::string TempDir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/socnav_trainer_test_" + name;
  std::filesystem::remove_all(d);
  return d;
}

// Small enough for CI: 2 envs, a 32-wide network, 600 steps of which 200 are warm-up.
nlohmann::json SmallSpec() {
  return nlohmann::json::parse(R"({
    "kind": "train", "name": "resume-test", "seed": 5, "layouts": ["WALLS-A"], "pedestrians": 1,
    "env_steps": 600, "num_envs": 2, "eval_every": 0, "checkpoint_every": 0, "log_every": 100,
    "sac": {"batch_size": 32, "hidden": 32, "warmup_steps": 200, "updates_per_step": 0.5, "buffer_size": 1000,
            "threads": 1}})");
}

// Trains `spec` uninterrupted and stopped-and-resumed: both end with the same weights; the checkpoint is
// refused by other configs; the exported policy runs an episode in evaluation.
void ExpectExactResume(const nlohmann::json& spec) {
  const int history = spec["sac"].value("lidar_history", 0);
  auto config = TrainConfig::FromJson(spec);
  ASSERT_TRUE(config.ok()) << config.status().message();
  const int critic_pedestrians = spec["sac"].value("critic_pedestrians", 0);
  const std::string tag = std::to_string(history) + spec.value("layout_sampling", "uniform") +
                          std::to_string(spec["sac"].value("n_step", 1)) + "c" + std::to_string(critic_pedestrians) +
                          (spec.contains("layout_sampling_average") ? "avg" : "") +
                          spec["sac"].value("critic_norm", "none") + spec.value("pedestrians_fit", "all") +
                          (spec["sac"].value("mirror", 0.0) > 0 ? "mirror" : "") +
                          "w" + std::to_string(spec["sac"].value("critic_hidden", 0)) +
                          (spec.value("restart_failures", 0.0) > 0 ? "restart" : "");

  TestSink sink_a(TempDir("a" + tag));
  auto a = Trainer::Create(*config, &sink_a);
  ASSERT_TRUE(a.ok()) << a.status().message();
  ASSERT_TRUE((*a)->Run().ok());
  EXPECT_EQ((*a)->env_steps(), 600);
  EXPECT_EQ((*a)->updates(), 200);  // 0.5 per step after 200 steps of warm-up
  const std::vector<float> uninterrupted = (*a)->FlatParameters();

  // The job is stopped at step 300 (150 vector steps), after learning began; it checkpoints and returns.
  TestSink sink_b(TempDir("b" + tag));
  sink_b.stop_after = 150;
  Status first = RunTrainJob(spec, sink_b);
  ASSERT_FALSE(first.ok());
  EXPECT_EQ(first.message().rfind("stopped", 0), 0u) << first.message();
  ASSERT_TRUE(std::filesystem::exists(sink_b.WorkDir() + "/checkpoint"));
  EXPECT_FALSE(std::filesystem::exists(sink_b.WorkDir() + "/checkpoint.tmp"));
  // A second attempt finds the checkpoint and finishes.
  sink_b.stop_after = -1;
  Status second = RunTrainJob(spec, sink_b);
  ASSERT_TRUE(second.ok()) << second.message();
  for (const char* name : {"policy.json", "policy.pt", "policy_weights.pt", "checkpoint"}) {
    EXPECT_NE(std::find(sink_b.artifacts.begin(), sink_b.artifacts.end(), name), sink_b.artifacts.end()) << name;
  }
  auto b = Trainer::Create(*config, nullptr);
  ASSERT_TRUE(b.ok());
  ASSERT_TRUE((*b)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint").ok());
  EXPECT_EQ((*b)->env_steps(), 600);
  EXPECT_EQ((*b)->updates(), 200);
  const std::vector<float> resumed = (*b)->FlatParameters();
  ASSERT_EQ(resumed.size(), uninterrupted.size());
  EXPECT_TRUE(resumed == uninterrupted) << "resumed weights differ from the uninterrupted run";

  // A checkpoint of another config (another width, lidar history, n-step or critic state) is refused with a
  // message, never silently used.
  const int n_step = spec["sac"].value("n_step", 1);
  const bool norm = spec["sac"].value("critic_norm", "none") == "layer";
  const double mirror = spec["sac"].value("mirror", 0.0);
  const int critic_hidden = spec["sac"].value("critic_hidden", 0);
  for (const auto& [key, value] : std::vector<std::pair<const char*, nlohmann::json>>{
           {"hidden", 16}, {"critic_hidden", critic_hidden == 0 ? 48 : 0},
           {"lidar_history", history == 0 ? 1 : 0}, {"n_step", n_step == 1 ? 2 : 1},
           {"critic_pedestrians", critic_pedestrians == 0 ? 2 : 0}, {"critic_norm", norm ? "none" : "layer"},
           {"mirror", mirror == 0.0 ? 0.5 : 0.0}}) {
    nlohmann::json other = spec;
    other["sac"][key] = value;
    auto c = Trainer::Create(*TrainConfig::FromJson(other), nullptr);
    ASSERT_TRUE(c.ok());
    Status refused = (*c)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint");
    EXPECT_FALSE(refused.ok()) << key;
    EXPECT_NE(refused.message().find("different config"), std::string::npos) << refused.message();
  }
  {
    nlohmann::json other = spec;
    other["layout_sampling"] = spec.value("layout_sampling", "uniform") == "uniform" ? "failures" : "uniform";
    other.erase("layout_sampling_average");  // "uniform" takes none
    auto c = Trainer::Create(*TrainConfig::FromJson(other), nullptr);
    ASSERT_TRUE(c.ok());
    EXPECT_FALSE((*c)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint").ok()) << "layout_sampling";
  }
  {
    nlohmann::json other = spec;
    other["restart_failures"] = spec.value("restart_failures", 0.0) > 0 ? 0.0 : 0.5;
    other.erase("restart_back");  // only with restarts
    auto c = Trainer::Create(*TrainConfig::FromJson(other), nullptr);
    ASSERT_TRUE(c.ok());
    EXPECT_FALSE((*c)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint").ok()) << "restart_failures";
  }
  if (spec.value("pedestrians_fit", "all") == "layout") {
    nlohmann::json other = spec;
    other.erase("pedestrians_fit");
    auto c = Trainer::Create(*TrainConfig::FromJson(other), nullptr);
    ASSERT_TRUE(c.ok());
    EXPECT_FALSE((*c)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint").ok()) << "pedestrians_fit";
  }
  if (spec.value("layout_sampling", "uniform") == "failures") {
    nlohmann::json other = spec;
    other["layout_sampling_average"] = spec.value("layout_sampling_average", 0.02) == 0.02 ? 0.1 : 0.02;
    auto c = Trainer::Create(*TrainConfig::FromJson(other), nullptr);
    ASSERT_TRUE(c.ok());
    EXPECT_FALSE((*c)->LoadCheckpoint(sink_b.WorkDir() + "/checkpoint").ok()) << "layout_sampling_average";
  }

  // The exported policy is evaluated with the history it was trained with: the evaluator's observation
  // has the trained width, and an episode runs to its end.
  auto policy = eval::MakePolicy({{"type", "sac"}, {"path", sink_b.WorkDir() + "/policy.json"}}, "policy");
  ASSERT_TRUE(policy.ok()) << policy.status().message();
  auto lay = layout::LoadNamed("WALLS-A");
  ASSERT_TRUE(lay.ok());
  auto scene = env::BuildScene(*lay, env::EnvConfig());
  ASSERT_TRUE(scene.ok());
  env::NavEnv e(*scene, env::EnvConfig());
  ASSERT_TRUE(e.Reset(11, 1).ok());
  (*policy)->BeginEpisode(e);
  int steps = 0;
  while (!e.Done()) {
    e.Step((*policy)->Act(e));
    ++steps;
  }
  EXPECT_GT(steps, 0);

  // Metrics were reported with the documented series names.
  bool has_loss = false, has_return = false;
  for (const auto& p : sink_a.metrics) {
    has_loss = has_loss || p["series"] == "loss/critic";
    has_return = has_return || p["series"] == "train/return";
  }
  EXPECT_TRUE(has_loss);
  EXPECT_TRUE(has_return);
}

TEST(Trainer, ResumedRunEndsWithTheWeightsOfAnUninterruptedOne) { ExpectExactResume(SmallSpec()); }

// Trains `spec` for 300 steps in TempDir(dir) and returns the policy.json it exports (null on a failure,
// which is also reported).
nlohmann::json ExportAfter300Steps(const nlohmann::json& spec, const std::string& dir) {
  TestSink sink(TempDir(dir));
  auto t = Trainer::Create(*TrainConfig::FromJson(spec), &sink);
  if (!t.ok() || !(*t)->Run(300).ok() || !(*t)->Export(sink.WorkDir()).ok()) {
    ADD_FAILURE() << dir << ": training or export failed";
    return nullptr;
  }
  std::ifstream is(sink.WorkDir() + "/policy.json");
  return nlohmann::json::parse(is);
}

// With previous lidar frames in the observation, the frames are part of the checkpoint.
TEST(Trainer, ResumeIsExactWithALidarHistory) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["lidar_history"] = 2;
  ExpectExactResume(spec);
}

// n-step targets: the steps still on their way to the buffer are part of the checkpoint, and a checkpoint of
// another n is refused (ExpectExactResume tries one); an n out of range is named.
TEST(Trainer, ResumeIsExactWithNStepTargets) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["n_step"] = 3;
  ExpectExactResume(spec);
  nlohmann::json bad = spec;
  bad["sac"]["n_step"] = 11;
  auto r = TrainConfig::FromJson(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("n_step"), std::string::npos) << r.status().message();
}

// `spec` with sac.`key` = `value` is refused at parsing with a message containing `message`.
void ExpectSacRefused(nlohmann::json spec, const char* key, const nlohmann::json& value, const std::string& message) {
  spec["sac"][key] = value;
  auto r = TrainConfig::FromJson(spec);
  ASSERT_FALSE(r.ok()) << key;
  EXPECT_NE(r.status().message().find(message), std::string::npos) << r.status().message();
}

// Critics that see the pedestrians: the critics' state is part of every stored row, the run resumes exactly,
// and the exported actor (ExpectExactResume evaluates it) takes the observation of a policy without it.
TEST(Trainer, ResumeIsExactWithACriticThatSeesPedestrians) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["critic_pedestrians"] = 2;
  spec["sac"]["lidar_history"] = 1;
  ExpectExactResume(spec);
  const nlohmann::json doc = ExportAfter300Steps(spec, "critic-export");
  EXPECT_EQ(doc["obs_dim"], 143 + 128);  // the env's observation and one lidar frame; no critic state
  EXPECT_EQ(doc["info"]["sac"]["critic_pedestrians"], 2);
  ExpectSacRefused(spec, "critic_pedestrians", 17, "critic_pedestrians");
}

// Pedestrian counts drawn up to each layout's maximum: the run resumes exactly and a checkpoint of the other
// setting is refused; the validator asks every layout for the minimum only under "layout", names the layout
// otherwise, and names bad values.
TEST(Trainer, PedestriansUpToEachLayoutsMaximum) {
  nlohmann::json spec = SmallSpec();
  spec["layouts"] = {"WALLS-A", "WALLS-F"};
  spec["pedestrians"] = {2, 6};  // WALLS-A allows 4, WALLS-F 6
  spec["pedestrians_fit"] = "layout";
  EXPECT_TRUE(ValidateTrainJob(spec).ok()) << ValidateTrainJob(spec).message();
  ExpectExactResume(spec);
  nlohmann::json all = spec;
  all.erase("pedestrians_fit");
  Status s = ValidateTrainJob(all);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pedestrians: 6 exceeds WALLS-A's maximum of 4 (pedestrians_fit \"layout\" lets each"),
            std::string::npos) << s.message();
  nlohmann::json high = spec;
  high["pedestrians"] = {5, 6};
  s = ValidateTrainJob(high);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pedestrians: 5 exceeds WALLS-A's maximum of 4 (pedestrians_fit \"layout\" needs"),
            std::string::npos) << s.message();
  nlohmann::json bad = spec;
  bad["pedestrians_fit"] = "most";
  s = ValidateTrainJob(bad);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pedestrians_fit: must be \"all\" or \"layout\", got \"most\""), std::string::npos)
      << s.message();
  nlohmann::json bare = SmallSpec();
  bare.erase("pedestrians");
  bare["pedestrians_fit"] = "layout";
  s = ValidateTrainJob(bare);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pedestrians_fit: \"layout\" needs pedestrians"), std::string::npos) << s.message();
}

// Layer-normalised critics: the run resumes exactly, a checkpoint without the norm is refused (and the other
// way round: ExpectExactResume tries both), the exported actor is the plain one (the norm is in the critics
// only), and a norm that does not exist is named.
TEST(Trainer, ResumeIsExactWithLayerNormalisedCritics) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["critic_norm"] = "layer";
  ExpectExactResume(spec);
  const nlohmann::json doc = ExportAfter300Steps(spec, "norm-export");
  EXPECT_EQ(doc["obs_dim"], 143);
  EXPECT_EQ(doc["info"]["sac"]["critic_norm"], "layer");
  ExpectSacRefused(spec, "critic_norm", "batch", "critic_norm: must be \"none\" or \"layer\", got \"batch\"");
}

// Critics wider than the actor: the run resumes exactly, a checkpoint of critics as wide as the actor is
// refused (and the other way round: ExpectExactResume tries both), the exported actor keeps `hidden` (32), a
// critic_hidden equal to hidden is the default's run and checkpoint, and a width out of range is named.
TEST(Trainer, ResumeIsExactWithWiderCritics) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["critic_hidden"] = 48;
  ExpectExactResume(spec);
  const nlohmann::json doc = ExportAfter300Steps(spec, "wide-export");
  EXPECT_EQ(doc["info"]["sac"]["critic_hidden"], 48);
  ASSERT_EQ(doc["trunk"].size(), 2u);
  EXPECT_EQ(doc["trunk"][0]["out"], 32);
  EXPECT_EQ(doc["trunk"][1]["out"], 32);

  nlohmann::json same = SmallSpec();
  same["sac"]["critic_hidden"] = 32;
  auto a = Trainer::Create(*TrainConfig::FromJson(SmallSpec()), nullptr);
  auto b = Trainer::Create(*TrainConfig::FromJson(same), nullptr);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE((*a)->Run(300).ok());
  ASSERT_TRUE((*b)->Run(300).ok());
  EXPECT_TRUE((*a)->FlatParameters() == (*b)->FlatParameters());
  auto wide = Trainer::Create(*TrainConfig::FromJson(spec), nullptr);
  ASSERT_TRUE(wide.ok());
  EXPECT_GT((*wide)->FlatParameters().size(), (*a)->FlatParameters().size());  // the critics' extra units
  TestSink sink(TempDir("wide-same"));
  sink.stop_after = 100;
  ASSERT_FALSE(RunTrainJob(same, sink).ok());
  auto c = Trainer::Create(*TrainConfig::FromJson(SmallSpec()), nullptr);
  ASSERT_TRUE(c.ok());
  Status loaded = (*c)->LoadCheckpoint(sink.WorkDir() + "/checkpoint");
  EXPECT_TRUE(loaded.ok()) << loaded.message();
  ExpectSacRefused(spec, "critic_hidden", 4097, "sac.critic_hidden: 4097 is out of range [0, 4096]");
}

// Mirrored transitions: the reflection draws come from the learner's generator, so the run resumes exactly; a
// checkpoint without them is refused (and the other way round); they change what is learned (the same seed
// ends with other weights than without), with the critics' state too; a share outside [0, 1] is named.
TEST(Trainer, ResumeIsExactWithMirroredTransitions) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["mirror"] = 0.5;
  spec["sac"]["lidar_history"] = 1;
  ExpectExactResume(spec);
  auto weights = [](const nlohmann::json& s) {
    auto t = Trainer::Create(*TrainConfig::FromJson(s), nullptr);
    EXPECT_TRUE(t.ok() && (*t)->Run().ok());
    return (*t)->FlatParameters();
  };
  nlohmann::json plain = spec;
  plain["sac"].erase("mirror");
  EXPECT_FALSE(weights(spec) == weights(plain));
  nlohmann::json critic = spec;
  critic["sac"]["critic_pedestrians"] = 2;
  nlohmann::json critic_plain = critic;
  critic_plain["sac"].erase("mirror");
  EXPECT_FALSE(weights(critic) == weights(critic_plain));
  const nlohmann::json doc = ExportAfter300Steps(spec, "mirror-export");
  EXPECT_EQ(doc["obs_dim"], 143 + 128);
  EXPECT_EQ(doc["info"]["sac"]["mirror"], 0.5);
  ExpectSacRefused(spec, "mirror", 1.5, "sac.mirror: 1.5 is out of range [0, 1]");
}

// Failure restarts: the restart draws come from the slots' generators and a restart's replay is in the
// checkpoint, so the run resumes exactly (stopped at step 300 with restarts under way); a checkpoint without them
// is refused; they change what is learned; perf.json counts them; values out of range are named.
TEST(Trainer, ResumeIsExactWithFailureRestarts) {
  nlohmann::json spec = SmallSpec();
  spec["restart_failures"] = 1.0;
  spec["restart_back"] = 1.0;
  spec["sac"]["lidar_history"] = 2;
  ExpectExactResume(spec);
  auto run = [](const nlohmann::json& s, nlohmann::json* perf) {
    auto t = Trainer::Create(*TrainConfig::FromJson(s), nullptr);
    EXPECT_TRUE(t.ok() && (*t)->Run().ok());
    *perf = (*t)->PerfSummary();
    return (*t)->FlatParameters();
  };
  nlohmann::json perf, plain_perf;
  nlohmann::json plain = spec;
  plain.erase("restart_failures");
  plain.erase("restart_back");
  EXPECT_FALSE(run(spec, &perf) == run(plain, &plain_perf));
  EXPECT_GT(perf["restarted_episodes"].get<long>(), 5) << perf.dump();
  EXPECT_EQ(plain_perf["restarted_episodes"].get<long>(), 0);

  nlohmann::json bad = SmallSpec();
  bad["restart_back"] = 2.0;
  Status s = ValidateTrainJob(bad);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("restart_back: only with restart_failures above 0"), std::string::npos) << s.message();
  bad["restart_failures"] = 0.5;
  EXPECT_TRUE(ValidateTrainJob(bad).ok());
  for (const auto& [key, value] : std::vector<std::pair<const char*, nlohmann::json>>{
           {"restart_failures", 1.5}, {"restart_failures", -0.1}, {"restart_failures", "often"},
           {"restart_back", 0.0}, {"restart_back", 31.0}}) {
    nlohmann::json b = bad;
    b[key] = value;
    s = ValidateTrainJob(b);
    ASSERT_FALSE(s.ok()) << key << " " << value;
    EXPECT_NE(s.message().find(key), std::string::npos) << s.message();
  }
}

// Layouts drawn by their failure rates: the rates are part of the checkpoint, the run resumes exactly, and the
// rates are reported per layout.
TEST(Trainer, ResumeIsExactWithFailureSampling) {
  nlohmann::json spec = SmallSpec();
  spec["layouts"] = {"WALLS-A", "WALLS-F"};
  spec["layout_sampling"] = "failures";
  ExpectExactResume(spec);
  TestSink sink(TempDir("rates"));
  auto t = Trainer::Create(*TrainConfig::FromJson(spec), &sink);
  ASSERT_TRUE(t.ok());
  ASSERT_TRUE((*t)->Run().ok());
  int rate_points = 0;
  for (const auto& p : sink.metrics) {
    if (p["series"] == "train/failure_rate/WALLS-F") {
      ++rate_points;
      EXPECT_GE(p["value"].get<double>(), 0.0);
      EXPECT_LE(p["value"].get<double>(), 1.0);
    }
  }
  EXPECT_GT(rate_points, 0);
  // A faster average resumes exactly too.
  spec["layout_sampling_average"] = 0.1;
  ExpectExactResume(spec);
}

TEST(Trainer, BadSpecsGetErrorsNamingTheField) {
  nlohmann::json spec = SmallSpec();
  spec["sac"]["batch_sise"] = 3;
  Status s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("sac.batch_sise"), std::string::npos) << s.message();
  spec = SmallSpec();
  spec["layouts"] = {"WALLS-A", "NO-SUCH-LAYOUT"};
  s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("layouts[1]"), std::string::npos) << s.message();
  spec = SmallSpec();
  spec["env"] = {{"reward", {{"potental", 1}}}};
  s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("potental"), std::string::npos) << s.message();
  spec = SmallSpec();
  spec["pedestrians"] = {3, 2};
  EXPECT_FALSE(ValidateTrainJob(spec).ok());
  spec = SmallSpec();
  spec["sac"]["lidar_head"] = "conv";
  spec["sac"]["lidar_near"] = 0.25;  // the conv head's second input channel
  EXPECT_TRUE(ValidateTrainJob(spec).ok());
  spec["sac"]["lidar_near"] = -0.5;
  s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("lidar_near"), std::string::npos) << s.message();
  spec = SmallSpec();
  spec["layout_sampling"] = "hardest";
  s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("layout_sampling"), std::string::npos) << s.message();
  // The failure average: only with "failures", and in (0, 1].
  spec = SmallSpec();
  spec["layout_sampling_average"] = 0.1;
  s = ValidateTrainJob(spec);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("layout_sampling_average: only with layout_sampling \"failures\""), std::string::npos)
      << s.message();
  spec["layout_sampling"] = "failures";
  EXPECT_TRUE(ValidateTrainJob(spec).ok());
  for (const nlohmann::json& bad : {nlohmann::json(0.0), nlohmann::json(1.5), nlohmann::json("fast")}) {
    spec["layout_sampling_average"] = bad;
    s = ValidateTrainJob(spec);
    ASSERT_FALSE(s.ok()) << bad;
    EXPECT_NE(s.message().find("layout_sampling_average"), std::string::npos) << s.message();
  }
  EXPECT_TRUE(ValidateTrainJob(SmallSpec()).ok());
}

// The easy task: the straight corridor WALLS-A without pedestrians. SAC must reach >= 90% success on the
// fixed evaluation episodes (20, deterministic actions) within a few thousand environment steps: it is
// evaluated every 1000 steps and passes at the first evaluation that reaches 90%, failing after 16000.
TEST(Trainer, LearnsToDriveAnEmptyCorridor) {
  nlohmann::json spec = nlohmann::json::parse(R"({
    "kind": "train", "name": "easy", "seed": 1, "layouts": ["WALLS-A"], "pedestrians": 0,
    "env_steps": 16000, "num_envs": 4, "eval_every": 0, "eval_episodes": 20, "checkpoint_every": 0,
    "log_every": 1000,
    "sac": {"batch_size": 128, "hidden": 128, "warmup_steps": 1000, "updates_per_step": 1.0, "threads": 1}})");
  auto config = TrainConfig::FromJson(spec);
  ASSERT_TRUE(config.ok()) << config.status().message();
  TestSink sink(TempDir("easy"), std::getenv("SOCNAV_VERBOSE") != nullptr);
  auto t = Trainer::Create(*config, &sink);
  ASSERT_TRUE(t.ok()) << t.status().message();
  double best = 0;
  long reached_at = -1;
  for (long steps = 1000; steps <= config->env_steps; steps += 1000) {
    ASSERT_TRUE((*t)->Run(steps).ok());
    const double success = (*t)->Evaluate()["success_rate"].get<double>();
    std::printf("easy task, step %ld: eval success %.2f\n", steps, success);
    best = std::max(best, success);
    if (success >= 0.9) {
      reached_at = steps;
      break;
    }
  }
  std::printf("perf: %s\n", (*t)->PerfSummary().dump().c_str());
  EXPECT_GE(best, 0.9) << "never reached 90% success within " << config->env_steps << " steps";
  EXPECT_GT(reached_at, 0);
}

}  // namespace
}  // namespace socnav::rl
