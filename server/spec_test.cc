#include "server/spec.h"

#include <gtest/gtest.h>

#include <set>

namespace socnav::server {
namespace {

LayoutCatalog Catalog() {
  LayoutCatalog c;
  for (const char* n : {"WALLS-A", "WALLS-B", "WALLS-D", "WALLS-E", "WALLS-F", "WALLS-H"}) c.max_pedestrians[n] = 16;
  c.training_sets["T1"] = {"WALLS-A", "WALLS-B", "WALLS-F"};
  return c;
}

bool HasField(const std::vector<FieldError>& errors, const std::string& field) {
  for (const auto& e : errors) {
    if (e.field == field) return true;
  }
  return false;
}

TEST(SpecTest, ValidSpecExpandsToTrainPerSeedAndEvalPerSeedAndCell) {
  const Json spec = Json::parse(R"({
    "name": "x",
    "policies": [{"name": "T1", "train": {"set": "T1", "pedestrians": [0, 2], "env_steps": 300, "seeds": [1, 2]}},
                 {"name": "ORCA", "baseline": "orca"}],
    "evaluate": {"layouts": {"WALLS-H": [2, 4]}, "runs": 1, "episodes": 3}})");
  ASSERT_TRUE(ValidateExperiment(spec, Catalog()).empty());
  const Expansion e = Expand(spec, Catalog());
  // 2 train + 2 seeds x 2 cells + 1 baseline x 2 cells
  ASSERT_EQ(e.jobs.size(), 2u + 4u + 2u);
  EXPECT_EQ(e.jobs[0].kind, "train");
  EXPECT_EQ(e.jobs[0].spec["layouts"], Json({"WALLS-A", "WALLS-B", "WALLS-F"}));
  int evals_with_dep = 0;
  for (const auto& j : e.jobs) {
    if (j.kind == "eval" && !j.depends_on.empty()) {
      ++evals_with_dep;
      EXPECT_EQ(j.spec["policy"]["type"], "sac");
      EXPECT_TRUE(j.inputs.contains("/policy/path"));
    }
  }
  EXPECT_EQ(evals_with_dep, 4);
}

TEST(SpecTest, ModelPolicyEvaluatesAnExportedPolicyWithoutTraining) {
  LayoutCatalog catalog = Catalog();
  catalog.models = {"t1"};
  const Json spec = Json::parse(R"js({
    "name": "m",
    "policies": [{"name": "T1 (models/t1)", "model": "t1"}, {"name": "ROS-NAV", "baseline": "ros-nav"}],
    "evaluate": {"layouts": {"WALLS-H": [6]}, "runs": 1, "episodes": 3}})js");
  ASSERT_TRUE(ValidateExperiment(spec, catalog).empty());
  const Expansion e = Expand(spec, catalog);
  ASSERT_EQ(e.jobs.size(), 2u);  // one eval each, no training
  EXPECT_EQ(e.jobs[0].kind, "eval");
  EXPECT_TRUE(e.jobs[0].depends_on.empty());
  EXPECT_EQ(e.jobs[0].spec["policy"]["type"], "sac");
  EXPECT_EQ(e.jobs[0].inputs["/policy/path"]["model"], "t1");
  EXPECT_EQ(e.jobs[0].policy_origin, "policies[0].model");

  Json bad = spec;
  bad["policies"][0]["model"] = "t9";
  auto errors = ValidateExperiment(bad, catalog);
  ASSERT_TRUE(HasField(errors, "policies[0].model"));
  EXPECT_NE(errors[0].message.find("t1"), std::string::npos) << "names the models there are: " << errors[0].message;
  bad["policies"][0]["train"] = {{"set", "T1"}, {"env_steps", 300}};
  bad["policies"][0]["model"] = "t1";
  EXPECT_TRUE(HasField(ValidateExperiment(bad, catalog), "policies[0]")) << "train and model together";
}

TEST(SpecTest, IdenticalTrainingIsOneJobSharedByPolicies) {
  const Json spec = Json::parse(R"({
    "name": "dup",
    "policies": [{"name": "a", "train": {"layouts": ["WALLS-A"], "pedestrians": 1, "env_steps": 300}},
                 {"name": "b", "train": {"layouts": ["WALLS-A"], "pedestrians": 1, "env_steps": 300}}],
    "evaluate": {"layouts": {"WALLS-H": 2}}})");
  ASSERT_TRUE(ValidateExperiment(spec, Catalog()).empty());
  const Expansion e = Expand(spec, Catalog());
  ASSERT_EQ(e.jobs.size(), 2u);  // one train, one eval, both serving a and b
  EXPECT_EQ(e.jobs[0].policies, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(e.jobs[1].policies, (std::vector<std::string>{"a", "b"}));
}

TEST(SpecTest, EveryBadFieldIsNamed) {
  const Json spec = Json::parse(R"({
    "name": "",
    "colour": "red",
    "policies": [{"name": "p", "train": {"set": "T9", "pedestrians": 99, "env_steps": 5, "seeds": [1, 1]}},
                 {"name": "p", "baseline": "nope"},
                 {"name": "q", "train": {"layouts": ["../etc/passwd"], "pedestrians": 1, "env_steps": 300}, "baseline": "orca"}],
    "evaluate": {"layouts": {"NOWHERE": [1], "WALLS-H": {"from": 4, "to": 2}}, "runs": 0, "episodes": 5, "record": 9}})");
  const auto errors = ValidateExperiment(spec, Catalog());
  for (const char* f : {"name", "colour", "policies[0].train.set", "policies[0].train.env_steps",
                        "policies[0].train.seeds[1]", "policies[1].name", "policies[1].baseline", "policies[2]",
                        "evaluate.layouts.NOWHERE", "evaluate.layouts.WALLS-H.to", "evaluate.runs", "evaluate.record"}) {
    EXPECT_TRUE(HasField(errors, f)) << f;
  }
}

// A training's pedestrian range must fit every layout; under pedestrians_fit "layout" only its min must, and
// its max may reach the largest layout's maximum.
TEST(SpecTest, PedestrianRangesFitEveryLayoutOrEachLayoutUnderFitLayout) {
  LayoutCatalog catalog = Catalog();
  catalog.max_pedestrians["WALLS-A"] = 4;
  Json spec = Json::parse(R"({
    "name": "fit",
    "policies": [{"name": "p", "train": {"layouts": ["WALLS-A", "WALLS-F"], "pedestrians": [3, 6], "env_steps": 300}}],
    "evaluate": {"layouts": {"WALLS-H": [3]}}})");
  EXPECT_TRUE(HasField(ValidateExperiment(spec, catalog), "policies[0].train.pedestrians[1]"));
  spec["policies"][0]["train"]["pedestrians_fit"] = "layout";
  EXPECT_TRUE(ValidateExperiment(spec, catalog).empty());
  spec["policies"][0]["train"]["pedestrians"] = {5, 6};
  EXPECT_TRUE(HasField(ValidateExperiment(spec, catalog), "policies[0].train.pedestrians[0]"));
  spec["policies"][0]["train"]["pedestrians"] = {3, 17};
  EXPECT_TRUE(HasField(ValidateExperiment(spec, catalog), "policies[0].train.pedestrians[1]"));
}

TEST(SpecTest, ProceduralLayoutsAndTheTestFamilyAreCells) {
  const Json spec = Json::parse(R"({
    "name": "proc",
    "policies": [{"name": "ROS-NAV", "baseline": "ros-nav"}],
    "evaluate": {"layouts": {"PROC-TEST-4": [3], "PROC-17": [2, 6]}, "runs": 1, "episodes": 5}})");
  ASSERT_TRUE(ValidateExperiment(spec, Catalog()).empty());
  const Expansion e = Expand(spec, Catalog());
  ASSERT_EQ(e.jobs.size(), 4u + 2u);  // one eval job per layout of the family, and per count of PROC-17
  std::set<std::string> layouts;
  for (const auto& j : e.jobs) layouts.insert(*j.layout + "/" + std::to_string(*j.pedestrians));
  EXPECT_EQ(layouts, (std::set<std::string>{"PROC-1000000/3", "PROC-1000001/3", "PROC-1000002/3", "PROC-1000003/3",
                                            "PROC-17/2", "PROC-17/6"}));
  // Generated layouts support 6 pedestrians; a family of 0 or 5000 layouts is no layout.
  Json bad = spec;
  bad["evaluate"]["layouts"] = {{"PROC-TEST-2", {7}}, {"PROC-TEST-5000", {1}}, {"PROC-x", {1}}};
  const auto errors = ValidateExperiment(bad, Catalog());
  for (const char* f : {"evaluate.layouts.PROC-TEST-2[0]", "evaluate.layouts.PROC-TEST-5000", "evaluate.layouts.PROC-x"}) {
    EXPECT_TRUE(HasField(errors, f)) << f;
  }
}

TEST(SpecTest, JobValidatorMessagesMapToSpecFields) {
  const Json spec = Json::parse(R"({
    "name": "x", "policies": [{"name": "a", "train": {"layouts": ["WALLS-A"], "pedestrians": 1, "env_steps": 300,
                                                     "sac": {"batch_size": 0}}}]})");
  ASSERT_TRUE(ValidateExperiment(spec, Catalog()).empty());
  const auto errors = ValidateJobs(Expand(spec, Catalog()), [](const Json& job) {
    return job["sac"]["batch_size"] == 0 ? Status::Error("sac.batch_size: must be in [1, 65536], got 0") : Status::Ok();
  });
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].field, "policies[0].train.sac.batch_size");
}

}  // namespace
}  // namespace socnav::server
