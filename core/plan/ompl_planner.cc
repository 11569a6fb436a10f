// RRT-Connect hosted by OMPL (plan::RrtPath::kOmpl and kReference), and MakeOmplPlanner, which picks an implementation.
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>

#include <ompl/base/DiscreteMotionValidator.h>
#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/datastructures/NearestNeighbors.h>
#include <ompl/util/Exception.h>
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

// RRT-Connect's trees as flat arrays of (x, y) searched linearly: the exact nearest node, as OMPL's GNAT
// finds it (both are exact; they could differ only on two nodes at exactly the same distance), without the
// metric tree's bookkeeping and the virtual distance calls, which dominate for trees of hundreds of nodes.
// T is RRTConnect's Motion*; its state is the 2-D real vector state.
template <typename T>
class FlatNearest : public ompl::NearestNeighbors<T> {
 public:
  bool reportsSortedResults() const override { return true; }
  void clear() override {
    data_.clear();
    xy_.clear();
  }
  void add(const T& d) override {
    const double* v = d->state->template as<ob::RealVectorStateSpace::StateType>()->values;
    data_.push_back(d);
    xy_.push_back(v[0]);
    xy_.push_back(v[1]);
  }
  bool remove(const T& d) override {
    for (size_t i = data_.size(); i-- > 0;) {
      if (data_[i] == d) {
        data_.erase(data_.begin() + i);
        xy_.erase(xy_.begin() + 2 * i, xy_.begin() + 2 * i + 2);
        return true;
      }
    }
    return false;
  }
  T nearest(const T& q) const override {
    if (data_.empty()) throw ompl::Exception("FlatNearest: no elements");
    const double* v = q->state->template as<ob::RealVectorStateSpace::StateType>()->values;
    const double qx = v[0], qy = v[1];
    double best = std::numeric_limits<double>::infinity();
    size_t pos = 0;
    const size_t n = data_.size();
    for (size_t i = 0; i < n; ++i) {
      const double dx = xy_[2 * i] - qx, dy = xy_[2 * i + 1] - qy;
      const double d = dx * dx + dy * dy;
      if (d < best) best = d, pos = i;
    }
    return data_[pos];
  }
  // Not used by RRT-Connect; complete for the interface.
  void nearestK(const T& q, std::size_t k, std::vector<T>& nbh) const override {
    nbh = data_;
    std::stable_sort(nbh.begin(), nbh.end(), [&](const T& a, const T& b) { return this->distFun_(a, q) < this->distFun_(b, q); });
    if (nbh.size() > k) nbh.resize(k);
  }
  void nearestR(const T& q, double radius, std::vector<T>& nbh) const override {
    nbh.clear();
    for (const T& d : data_) {
      if (this->distFun_(d, q) <= radius) nbh.push_back(d);
    }
    std::stable_sort(nbh.begin(), nbh.end(), [&](const T& a, const T& b) { return this->distFun_(a, q) < this->distFun_(b, q); });
  }
  std::size_t size() const override { return data_.size(); }
  void list(std::vector<T>& data) const override { data = data_; }

 private:
  std::vector<T> data_;
  std::vector<double> xy_;
};

// The clearance test inline (Grid::ClearanceAt's formula), without the std::function hop.
class ClearanceChecker : public ob::StateValidityChecker {
 public:
  ClearanceChecker(ob::SpaceInformation* si, const layout::Grid* grid, double clearance)
      : ob::StateValidityChecker(si), g_(grid), c_(clearance) {}
  double Clearance(double x, double y) const {
    const int ix = static_cast<int>(std::floor((x - g_->origin.x()) / g_->resolution));
    const int iy = static_cast<int>(std::floor((y - g_->origin.y()) / g_->resolution));
    return g_->InBounds(ix, iy) ? g_->clearance[g_->Index(ix, iy)] : 0.0;
  }
  bool Valid(double x, double y) const { return Clearance(x, y) >= c_; }
  // Whether the disc of radius r round (x, y) lies inside the grid's extent.
  bool DiscInGrid(double x, double y, double r) const {
    return x - r >= g_->origin.x() && y - r >= g_->origin.y() && x + r < g_->origin.x() + g_->width * g_->resolution &&
           y + r < g_->origin.y() + g_->height * g_->resolution;
  }
  double clearance() const { return c_; }
  double resolution() const { return g_->resolution; }
  bool isValid(const ob::State* state) const override {
    const double* v = state->as<ob::RealVectorStateSpace::StateType>()->values;
    return Valid(v[0], v[1]);
  }

 private:
  const layout::Grid* g_;
  double c_;
};

// DiscreteMotionValidator's test (the end state, then the validSegmentCount - 1 interpolated states between,
// by the space's own interpolation), with the clearance test called directly. A motion is valid when every
// one of those states is, whatever the order they are checked in; bisection finds a blocked one early, as
// OMPL's does. The lastValid variant is OMPL's own.
//
// Whole runs of states are passed without testing each when the clearance proves them valid: clearance is
// a distance to the nearest occupied cell (less half a cell), so it falls by at most the distance moved
// between cell centres, and a state's cell centre is within half a cell diagonal h of it. A run of states
// within D of a tested state m whose cell has clearance C is therefore all valid when C - clearance >=
// D + 2h (+ 1e-4 m for float rounding) and the disc stays on the grid. The verdict is the per-state one.
class ClearanceMotionValidator : public ob::MotionValidator {
 public:
  ClearanceMotionValidator(ob::SpaceInformation* si, const ClearanceChecker* checker)
      : ob::MotionValidator(si), checker_(checker), fallback_(si), test_(si->allocState()) {}
  ~ClearanceMotionValidator() override { si_->freeState(test_); }
  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    if (!checker_->isValid(s2)) {
      ++invalid_;
      return false;
    }
    const ob::StateSpace* space = si_->getStateSpace().get();
    const int nd = static_cast<int>(space->validSegmentCount(s1, s2));
    bool ok = true;
    if (nd >= 2) {
      stack_.clear();
      stack_.emplace_back(1, nd - 1);
      const double* v = test_->as<ob::RealVectorStateSpace::StateType>()->values;
      const double* a = s1->as<ob::RealVectorStateSpace::StateType>()->values;
      const double* b = s2->as<ob::RealVectorStateSpace::StateType>()->values;
      const double step = std::hypot(b[0] - a[0], b[1] - a[1]) / nd;  // m between consecutive states
      const double margin = std::sqrt(2.0) * checker_->resolution() + 1e-4;
      const double need = checker_->clearance();
      while (!stack_.empty() && ok) {
        const auto [lo, hi] = stack_.back();
        stack_.pop_back();
        const int mid = (lo + hi) / 2;
        space->interpolate(s1, s2, static_cast<double>(mid) / static_cast<double>(nd), test_);
        const double clear = checker_->Clearance(v[0], v[1]);
        if (!(clear >= need)) {
          ok = false;
          break;
        }
        const double reach = std::max(mid - lo, hi - mid) * step + margin;
        if (clear - need >= reach && checker_->DiscInGrid(v[0], v[1], reach)) continue;  // the whole run
        if (lo < mid) stack_.emplace_back(lo, mid - 1);
        if (hi > mid) stack_.emplace_back(mid + 1, hi);
      }
    }
    if (ok) {
      ++valid_;
    } else {
      ++invalid_;
    }
    return ok;
  }
  bool checkMotion(const ob::State* s1, const ob::State* s2, std::pair<ob::State*, double>& last_valid) const override {
    return fallback_.checkMotion(s1, s2, last_valid);
  }

 private:
  const ClearanceChecker* checker_;
  ob::DiscreteMotionValidator fallback_;
  ob::State* test_;
  mutable std::vector<std::pair<int, int>> stack_;
};

class OmplPlanner : public GlobalPlanner {
 public:
  // `iterations`: termination-condition checks allowed, about one per RRT-Connect iteration.
  OmplPlanner(std::shared_ptr<const layout::Layout> layout, double clearance, int iterations, bool reference)
      : layout_(std::move(layout)), clearance_(clearance), iterations_(iterations), reference_(reference) {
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
    ob::SpaceInformation* si = setup_->getSpaceInformation().get();
    if (reference_) {
      setup_->setStateValidityChecker([grid, c](const ob::State* state) {
        const auto* s = state->as<ob::RealVectorStateSpace::StateType>();
        return grid->ClearanceAt(Vec2(s->values[0], s->values[1])) >= c;
      });
    } else {
      auto checker = std::make_shared<ClearanceChecker>(si, grid, c);
      setup_->setStateValidityChecker(checker);
      si->setMotionValidator(std::make_shared<ClearanceMotionValidator>(si, checker.get()));
    }
    const Vec2 size = layout_->world_max - layout_->world_min;
    // Check motions every half grid cell.
    setup_->getSpaceInformation()->setStateValidityCheckingResolution(0.5 * grid->resolution / size.maxCoeff());
    auto rrt = std::make_shared<og::RRTConnect>(setup_->getSpaceInformation());
    setup_->setPlanner(rrt);
    setup_->setup();
    if (!reference_) {
      rrt->setNearestNeighbors<FlatNearest>();
      components_ = internal::SharedComponents(layout_, c);
    }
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
    // Start and goal in different components: RRT-Connect would spend its whole budget and fail, so the
    // answer is the same without it (the reference path runs it).
    if (components_ && internal::ApartOnGrid(*components_, g, start, goal)) {
      result.error = PlanError::kNoPath;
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
    result.path = Shortcut(g, points, clearance_, reference_);
    return result;
  }

 private:
  std::shared_ptr<const layout::Layout> layout_;
  double clearance_;
  int iterations_;
  bool reference_;
  Rng rng_;
  std::unique_ptr<og::SimpleSetup> setup_;
  std::shared_ptr<const std::vector<uint16_t>> components_;  // at clearance_; null on the reference path
};

}  // namespace

const char* RrtPathName(RrtPath path) {
  switch (path) {
    case RrtPath::kOwn: return "own";
    case RrtPath::kOmpl: return "ompl";
    case RrtPath::kReference: return "reference";
  }
  return "?";
}

std::unique_ptr<GlobalPlanner> MakeOmplPlanner(std::shared_ptr<const layout::Layout> layout, double clearance,
                                               int iterations, RrtPath path) {
  if (path == RrtPath::kOwn) return internal::MakeOwnRrtConnect(std::move(layout), clearance, iterations);
  return std::make_unique<OmplPlanner>(std::move(layout), clearance, iterations, path == RrtPath::kReference);
}

}  // namespace socnav::plan
