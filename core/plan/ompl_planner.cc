// OMPL's stock RRT-Connect (plan::RrtPath::kReference), and MakeOmplPlanner, which picks an implementation.
#include <algorithm>
#include <cmath>
#include <mutex>

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateSampler.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include "core/base/rng.h"
#include "core/plan/planner.h"
#include "core/plan/rrt_internal.h"

namespace socnav::plan {

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

// Uniform sampler over the plane drawn from a generator we seed per plan (OMPL's own RNGs are seeded globally).
class SeededSampler : public ob::StateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, Rng* rng) : ob::StateSampler(space), rng_(rng) {}

  void sampleUniform(ob::State* state) override {
    const auto& b = space_->as<ob::RealVectorStateSpace>()->getBounds();
    auto* s = state->as<ob::RealVectorStateSpace::StateType>();
    for (int i = 0; i < 2; ++i) s->values[i] = rng_->Uniform(b.low[i], b.high[i]);
  }
  void sampleUniformNear(ob::State* state, const ob::State* near, double distance) override {
    const auto& b = space_->as<ob::RealVectorStateSpace>()->getBounds();
    auto* s = state->as<ob::RealVectorStateSpace::StateType>();
    const auto* n = near->as<ob::RealVectorStateSpace::StateType>();
    for (int i = 0; i < 2; ++i) {
      s->values[i] = std::clamp(n->values[i] + rng_->Uniform(-distance, distance), b.low[i], b.high[i]);
    }
  }
  void sampleGaussian(ob::State* state, const ob::State* mean, double std_dev) override {
    const auto& b = space_->as<ob::RealVectorStateSpace>()->getBounds();
    auto* s = state->as<ob::RealVectorStateSpace::StateType>();
    const auto* m = mean->as<ob::RealVectorStateSpace::StateType>();
    for (int i = 0; i < 2; ++i) {
      s->values[i] = std::clamp(m->values[i] + std_dev * rng_->Normal(), b.low[i], b.high[i]);
    }
  }

 private:
  Rng* rng_;
};

class OmplPlanner : public GlobalPlanner {
 public:
  // `iterations`: termination-condition checks allowed, about one per RRT-Connect iteration.
  OmplPlanner(std::shared_ptr<const layout::Layout> layout, double clearance, int iterations)
      : layout_(std::move(layout)), clearance_(clearance), iterations_(iterations) {
    static std::once_flag quiet;
    std::call_once(quiet, [] {
      ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
      ompl::RNG::setSeed(1);  // OMPL's internal generators: fixed, never time-seeded
    });
    auto space = std::make_shared<ob::RealVectorStateSpace>(2);
    ob::RealVectorBounds bounds(2);
    bounds.setLow(0, layout_->world_min.x());
    bounds.setLow(1, layout_->world_min.y());
    bounds.setHigh(0, layout_->world_max.x());
    bounds.setHigh(1, layout_->world_max.y());
    space->setBounds(bounds);
    Rng* rng = &rng_;
    space->setStateSamplerAllocator([rng](const ob::StateSpace* s) { return std::make_shared<SeededSampler>(s, rng); });
    setup_ = std::make_unique<og::SimpleSetup>(space);
    const layout::Grid* grid = &layout_->grid;
    const double c = clearance_;
    setup_->setStateValidityChecker([grid, c](const ob::State* state) {
      const auto* s = state->as<ob::RealVectorStateSpace::StateType>();
      return grid->ClearanceAt(Vec2(s->values[0], s->values[1])) >= c;
    });
    const Vec2 size = layout_->world_max - layout_->world_min;
    // Check motions every half grid cell.
    setup_->getSpaceInformation()->setStateValidityCheckingResolution(0.5 * grid->resolution / size.maxCoeff());
    auto rrt = std::make_shared<og::RRTConnect>(setup_->getSpaceInformation());
    setup_->setPlanner(rrt);
    setup_->setup();
  }

  PlanResult Plan(const Vec2& start, const Vec2& goal, uint64_t seed) override {
    PlanResult result;
    const layout::Grid& g = layout_->grid;
    if (g.ClearanceAt(start) < clearance_) {
      result.error = PlanError::kStartOccupied;
      return result;
    }
    if (g.ClearanceAt(goal) < clearance_) {
      result.error = PlanError::kGoalOccupied;
      return result;
    }
    rng_.Seed(seed);
    setup_->clear();
    ob::ScopedState<ob::RealVectorStateSpace> s(setup_->getStateSpace()), t(setup_->getStateSpace());
    s[0] = start.x();
    s[1] = start.y();
    t[0] = goal.x();
    t[1] = goal.y();
    setup_->setStartAndGoalStates(s, t);
    int checks = 0;
    const int budget = iterations_;
    ob::PlannerTerminationCondition ptc([&checks, budget] { return ++checks > budget; });
    const ob::PlannerStatus status = setup_->getPlanner()->solve(ptc);
    if (status != ob::PlannerStatus::EXACT_SOLUTION) {
      result.error = checks > iterations_ ? PlanError::kTimeout : PlanError::kNoPath;
      return result;
    }
    auto* path = setup_->getProblemDefinition()->getSolutionPath()->as<og::PathGeometric>();
    std::vector<Vec2> points;
    for (size_t i = 0; i < path->getStateCount(); ++i) {
      const auto* st = path->getState(i)->as<ob::RealVectorStateSpace::StateType>();
      points.emplace_back(st->values[0], st->values[1]);
    }
    result.path = Shortcut(g, points, clearance_, true);
    return result;
  }

 private:
  std::shared_ptr<const layout::Layout> layout_;
  double clearance_;
  int iterations_;
  Rng rng_;
  std::unique_ptr<og::SimpleSetup> setup_;
};

}  // namespace

const char* RrtPathName(RrtPath path) {
  switch (path) {
    case RrtPath::kOwn: return "own";
    case RrtPath::kReference: return "reference";
  }
  return "?";
}

std::unique_ptr<GlobalPlanner> MakeOmplPlanner(std::shared_ptr<const layout::Layout> layout, double clearance,
                                               int iterations, RrtPath path) {
  if (path == RrtPath::kOwn) return internal::MakeOwnRrtConnect(std::move(layout), clearance, iterations);
  return std::make_unique<OmplPlanner>(std::move(layout), clearance, iterations);
}

}  // namespace socnav::plan
