// OrcaObstacles' edge index (bit sets per 2 m cell, and PrepareRange's per-cell lists): on every shipped layout
// it finds every edge the full scan finds, and the velocities ORCA computes with it are bitwise those of the
// full scan.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include <Eigen/Geometry>

#include "core/base/rng.h"
#include "core/layout/layout.h"
#include "core/ped/orca.h"

namespace socnav::ped {
namespace {

using geom::Vec2;

double DistToEdge(const OrcaObstacles::Vertex& v, const Vec2& pos) {
  const Vec2 rel = pos - v.point;
  const double along = std::clamp(rel.dot(v.unit_dir), 0.0, v.length);
  return (rel - along * v.unit_dir).norm();
}

struct World {
  std::string name;
  std::shared_ptr<const layout::Layout> layout;
  Eigen::AlignedBox2d box;  // the outlines' bounding box, grown by 2 m
};

std::vector<World> Worlds() {
  std::vector<World> out;
  for (const std::string& name : layout::LayoutNames()) {
    auto l = layout::LoadNamed(name);
    EXPECT_TRUE(l.ok()) << name << ": " << l.status().message();
    if (!l.ok()) continue;
    World w{name, *l, {}};
    for (const auto& poly : (*l)->outlines)
      for (const Vec2& p : poly) w.box.extend(p);
    w.box.extend(w.box.min() - Vec2(2, 2));
    w.box.extend(w.box.max() + Vec2(2, 2));
    out.push_back(w);
  }
  return out;
}

// Every edge within range of random points is among EdgesNear's; bit sets alone, or with the per-cell lists
// of PrepareRange(4.3) (queries up to 4.3 read the lists).
void ExpectSuperset(const World& w, bool lists) {
  OrcaObstacles obstacles(w.layout->outlines, /*as_given=*/true);
  if (lists) obstacles.PrepareRange(4.3);
  ASSERT_GT(obstacles.num_edges(), 0u) << w.name;
  Rng rng(17);
  std::vector<int> near, facing, scratch;
  size_t listed = 0, total = 0, listed_at_range = 0, facing_at_range = 0;
  for (int k = 0; k < 2000; ++k) {
    const Vec2 pos(rng.Uniform(w.box.min().x(), w.box.max().x()), rng.Uniform(w.box.min().y(), w.box.max().y()));
    // With lists, half the queries at the range they were built for (what ORCA asks), the rest below and above.
    const double range = lists && k % 2 == 0 ? 4.3 : rng.Uniform(0.1, 8.0);
    obstacles.EdgesNear(pos, range, &near);
    std::sort(near.begin(), near.end());
    ASSERT_TRUE(std::adjacent_find(near.begin(), near.end()) == near.end()) << w.name;
    for (int i = 0; i < static_cast<int>(obstacles.num_edges()); ++i) {
      if (DistToEdge(obstacles.vertices()[i], pos) < range) {
        ASSERT_TRUE(std::binary_search(near.begin(), near.end(), i))
            << w.name << (lists ? " (lists)" : "") << ": edge " << i << " missing at (" << pos.transpose()
            << ") range " << range;
      }
    }
    listed += near.size();
    total += obstacles.num_edges();
    // FacingEdgesNear: every edge within range whose outer side pos is on (the edges ORCA keeps), and
    // nothing EdgesNear does not give.
    const OrcaObstacles::EdgeSpan span = obstacles.FacingEdgesNear(pos, range, &scratch);
    facing.assign(span.begin(), span.end());
    std::sort(facing.begin(), facing.end());  // the lists give them nearest the cell's centre first
    ASSERT_TRUE(std::adjacent_find(facing.begin(), facing.end()) == facing.end()) << w.name;
    ASSERT_TRUE(std::includes(near.begin(), near.end(), facing.begin(), facing.end())) << w.name;
    for (int i = 0; i < static_cast<int>(obstacles.num_edges()); ++i) {
      const OrcaObstacles::Vertex& v = obstacles.vertices()[i];
      if (DistToEdge(v, pos) < range && geom::Cross(v.unit_dir, pos - v.point) < 0.0) {
        ASSERT_TRUE(std::binary_search(facing.begin(), facing.end(), i))
            << w.name << (lists ? " (lists)" : "") << ": facing edge " << i << " missing at (" << pos.transpose()
            << ") range " << range;
      }
    }
    if (lists && range == 4.3) {
      listed_at_range += near.size();
      facing_at_range += facing.size();
    }
  }
  // The point of the index: far fewer candidates than edges on the larger maps.
  if (obstacles.num_edges() > 100) {
    EXPECT_LT(listed, total / 2) << w.name;
  }
  // And of the facing lists: fewer candidates than the lists at the range they were built for.
  if (lists) {
    EXPECT_LT(facing_at_range, listed_at_range) << w.name;
  }
}

TEST(OrcaIndex, FindsEveryEdgeTheFullScanFindsOnEveryLayout) {
  const auto worlds = Worlds();
  ASSERT_GE(worlds.size(), 5u);
  for (const World& w : worlds) {
    ExpectSuperset(w, false);
    ExpectSuperset(w, true);
  }
}

TEST(OrcaIndex, VelocitiesAreBitwiseThoseOfTheFullScanOnEveryLayout) {
  for (const World& w : Worlds()) {
    OrcaObstacles indexed(w.layout->outlines, /*as_given=*/true);
    OrcaObstacles listed(w.layout->outlines, /*as_given=*/true);
    listed.PrepareRange(ObstacleRange(2.0, 2.0, 0.3));  // the agents below, as BuildScene does
    OrcaObstacles scan(w.layout->outlines, /*as_given=*/true);
    scan.set_indexed(false);
    OrcaParams params;
    params.time_horizon_obst = 2.0;
    params.unsteered_hard = true;
    Rng rng(23);
    std::vector<Vec2> va, vb;
    for (int trial = 0; trial < 50; ++trial) {
      std::vector<OrcaAgent> agents(12);
      for (size_t i = 0; i < agents.size(); ++i) {
        OrcaAgent& a = agents[i];
        a.position = Vec2(rng.Uniform(w.box.min().x(), w.box.max().x()), rng.Uniform(w.box.min().y(), w.box.max().y()));
        a.velocity = Vec2(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
        a.pref_velocity = Vec2(rng.Uniform(-2, 2), rng.Uniform(-2, 2));
        a.radius = 0.3;
        a.max_speed = 2.0;
        a.steered = i != 0;
      }
      ComputeOrcaVelocities(agents, scan, params, 0.25, &vb);
      for (const OrcaObstacles* o : {&indexed, &listed}) {
        ComputeOrcaVelocities(agents, *o, params, 0.25, &va);
        ASSERT_EQ(va.size(), vb.size());
        for (size_t i = 0; i < va.size(); ++i) {
          ASSERT_EQ(va[i].x(), vb[i].x()) << w.name << " trial " << trial << " agent " << i << (o == &listed ? " (lists)" : "");
          ASSERT_EQ(va[i].y(), vb[i].y()) << w.name << " trial " << trial << " agent " << i << (o == &listed ? " (lists)" : "");
        }
      }
    }
  }
}

}  // namespace
}  // namespace socnav::ped
