#include "server/store.h"

#include "server/results.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace socnav::server {
namespace {

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("socnav_store_test_" + std::to_string(getpid()));
    std::filesystem::remove_all(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  int64_t OneTrainJob(Store& store) {
    Expansion e;
    ExpandedJob j;
    j.kind = "train";
    j.policies = {"p"};
    j.seed = 1;
    j.spec = {{"kind", "train"}};
    e.jobs.push_back(j);
    const auto r = store.CreateExperiment({{"name", "t"}, {"policies", Json::array()}}, e, "", "h");
    return store.ExperimentJobs(r.id).at(0).id;
  }
  std::filesystem::path dir_;
};

TEST_F(StoreTest, LeaseGuardsWorkerCallsAndStateSurvivesReopen) {
  int64_t job;
  {
    Store store(dir_.string());
    job = OneTrainJob(store);
    ASSERT_TRUE(store.StartAttempt(job, "L1", Now() + 10, Now()));
    EXPECT_FALSE(store.AddMetrics(job, "stale", Json::array()));
    EXPECT_TRUE(store.AddMetrics(job, "L1", Json::parse(R"([{"series": "train/return", "step": 10, "value": 1.5}])")));
    // A lost attempt is requeued with its failure counted; the old lease is dead.
    EXPECT_EQ(store.EndAttemptWithoutResult(job, "L1", "crash", true, 3, 0, Now()), "queued");
    EXPECT_FALSE(store.AddMetrics(job, "L1", Json::array()));
  }
  Store reopened(dir_.string());
  const auto j = reopened.GetJob(job);
  ASSERT_TRUE(j);
  EXPECT_EQ(j->state, "queued");
  EXPECT_EQ(j->failures, 1);
  EXPECT_EQ(reopened.MetricPointCount(), 1);
}

TEST_F(StoreTest, CurvesAreBucketMeansAndHandleOutOfOrderBatches) {
  Store store(dir_.string());
  const int64_t job = OneTrainJob(store);
  ASSERT_TRUE(store.StartAttempt(job, "L", Now() + 10, Now()));
  Json batch = Json::array();
  for (int s = 0; s < 1000; ++s) batch.push_back({{"series", "x"}, {"step", s}, {"value", s % 10}, {"wall_time", 0}});
  ASSERT_TRUE(store.AddMetrics(job, "L", batch));
  // A retried attempt re-sends steps 500..599 (value 100): the sums are recomputed behind it.
  Json again = Json::array();
  for (int s = 500; s < 600; ++s) again.push_back({{"series", "x"}, {"step", s}, {"value", 100}, {"wall_time", 0}});
  ASSERT_TRUE(store.AddMetrics(job, "L", again));
  const auto curves = store.Curves(store.GetJob(job)->experiment_id, 10, "");
  ASSERT_EQ(curves.size(), 1u);
  ASSERT_EQ(curves[0].points.size(), 10u);
  EXPECT_NEAR(curves[0].points[0][1], 4.5, 1e-9);          // steps 0..99: mean of 0..9
  EXPECT_NEAR(curves[0].points[0][0], 49.5, 1e-9);         // mean step
  EXPECT_NEAR(curves[0].points[5][1], (4.5 * 100 + 100 * 100) / 200.0, 1e-9);  // steps 500..599, both attempts
  EXPECT_NEAR(curves[0].points[9][1], 4.5, 1e-9);
}

TEST_F(StoreTest, IdempotencyKeyReturnsSameExperimentOrConflict) {
  Store store(dir_.string());
  const auto a = store.CreateExperiment({{"name", "a"}}, {}, "k", "h1");
  const auto b = store.CreateExperiment({{"name", "a"}}, {}, "k", "h1");
  const auto c = store.CreateExperiment({{"name", "a"}}, {}, "k", "h2");
  EXPECT_EQ(a.kind, CreateResult::kCreated);
  EXPECT_EQ(b.kind, CreateResult::kExisting);
  EXPECT_EQ(b.id, a.id);
  EXPECT_EQ(c.kind, CreateResult::kKeyConflict);
  EXPECT_EQ(store.ExperimentCount(), 1);
}


TEST_F(StoreTest, ResumedAttemptKeepsWhatWasStoredAndStoresNoStepTwice) {
  Store store(dir_.string());
  const int64_t job = OneTrainJob(store);
  ASSERT_TRUE(store.StartAttempt(job, "L1", Now() + 10, Now()));
  Json first = Json::array();
  for (int s = 0; s < 1000; ++s) first.push_back({{"series", "x"}, {"step", s}, {"value", 1}, {"wall_time", s}});
  ASSERT_TRUE(store.AddMetrics(job, "L1", first));
  ASSERT_EQ(store.EndAttemptWithoutResult(job, "L1", "crash", true, 3, 0, Now()), "queued");
  // The next attempt resumes from a checkpoint at step 500 and redoes the steps after it.
  ASSERT_TRUE(store.StartAttempt(job, "L2", Now() + 10, Now()));
  Json second = Json::array();
  for (int s = 500; s < 1100; ++s) second.push_back({{"series", "x"}, {"step", s}, {"value", 2}, {"wall_time", s}});
  ASSERT_TRUE(store.AddMetrics(job, "L2", second));
  Json more = Json::array();
  for (int s = 1100; s < 1200; ++s) more.push_back({{"series", "x"}, {"step", s}, {"value", 2}, {"wall_time", s}});
  ASSERT_TRUE(store.AddMetrics(job, "L2", more));
  EXPECT_EQ(store.MetricPointCount(), 1200);
  const auto curves = store.Curves(store.GetJob(job)->experiment_id, 5000, "");
  ASSERT_EQ(curves.size(), 1u);
  ASSERT_EQ(curves[0].points.size(), 1200u);
  for (size_t i = 0; i < curves[0].points.size(); ++i) {
    EXPECT_EQ(curves[0].points[i][0], static_cast<double>(i));
    EXPECT_EQ(curves[0].points[i][1], i < 1000 ? 1.0 : 2.0) << "step " << i;  // acknowledged points stay
  }
  // Downsampled means see each step once.
  const auto twelve = store.Curves(store.GetJob(job)->experiment_id, 12, "");
  EXPECT_NEAR(twelve[0].points[0][1], 1.0, 1e-9);
  EXPECT_NEAR(twelve[0].points[11][1], 2.0, 1e-9);
}

TEST_F(StoreTest, StepsOutsideTheIntegerRangeAreRejectedAndNothingIsStored) {
  Store store(dir_.string());
  const int64_t job = OneTrainJob(store);
  ASSERT_TRUE(store.StartAttempt(job, "L", Now() + 10, Now()));
  for (const char* bad : {R"([{"series": "x", "step": 1, "value": 1}, {"series": "x", "step": 1e30, "value": 1}])",
                          R"([{"series": "x", "step": -5, "value": 1}])"}) {
    EXPECT_THROW(store.AddMetrics(job, "L", Json::parse(bad)), std::invalid_argument) << bad;
  }
  EXPECT_EQ(store.MetricPointCount(), 0);
}

TEST_F(StoreTest, ASecondStoreOnTheSameFolderIsRefused) {
  Store store(dir_.string());
  try {
    Store second(dir_.string());
    FAIL() << "a second Store opened a folder in use";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("in use by another socnavd (pid " + std::to_string(getpid())), std::string::npos)
        << e.what();
  }
}


TEST_F(StoreTest, CachedCurvesBodyIsCurvesJsonAndFollowsNewPoints) {
  Store store(dir_.string());
  const int64_t job = OneTrainJob(store);
  ASSERT_TRUE(store.StartAttempt(job, "L", Now() + 10, Now()));
  auto add = [&](int from, int to) {
    Json batch = Json::array();
    for (int s = from; s < to; ++s) {
      batch.push_back({{"series", s % 2 ? "a" : "b\xff"}, {"step", s}, {"value", s * 0.5}, {"wall_time", s * 0.01}});
    }
    ASSERT_TRUE(store.AddMetrics(job, "L", batch));
  };
  add(0, 3000);
  const auto e = *store.GetExperiment(store.GetJob(job)->experiment_id);
  CurveCache cache;
  auto expected = [&](int points, const std::string& filter) {
    return CurvesJson(store, e, store.ExperimentJobs(e.id), points, filter)
        .dump(-1, ' ', false, Json::error_handler_t::replace);
  };
  const auto jobs = store.ExperimentJobs(e.id);
  const std::string first = CurvesBody(store, cache, e, jobs, 100, "");
  EXPECT_EQ(first, expected(100, ""));
  EXPECT_EQ(cache.misses(), 2);
  EXPECT_EQ(CurvesBody(store, cache, e, jobs, 100, ""), expected(100, ""));
  EXPECT_EQ(cache.hits(), 2);  // the second request computed nothing
  EXPECT_EQ(CurvesBody(store, cache, e, jobs, 5000, "a"), expected(5000, "a"));
  // New points: the grown series is computed again, the answer is the new one.
  add(3000, 3100);
  const std::string grown = CurvesBody(store, cache, e, jobs, 100, "");
  EXPECT_EQ(grown, expected(100, ""));
  EXPECT_NE(grown, first);
}

}  // namespace
}  // namespace socnav::server
