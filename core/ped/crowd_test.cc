#include "core/ped/crowd.h"

#include <gtest/gtest.h>

#include "core/layout/layout.h"

namespace socnav::ped {
namespace {

using geom::Vec2;

// CIRCLE pairs starts[i] with ends[i] (antipodes on the 4 m circle round (10, 10)) and says "paired": each
// pedestrian crosses to its antipode, then walks back to where it started, and so on.
TEST(Crowd, PairedPedestriansWalkToTheirAntipodeAndBack) {
  auto layout = layout::LoadNamed("CIRCLE");
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  ASSERT_TRUE((*layout)->pedestrians_paired);
  PedestrianRouter router(*layout, 0.35);
  OrcaObstacles obstacles((*layout)->outlines, /*as_given=*/true);
  CrowdParams params;
  params.pref_speed = params.max_speed = 1.0;
  Crowd crowd(**layout, router, obstacles, params);
  Rng rng(7);
  ASSERT_TRUE(crowd.Spawn(5, Vec2(10, 6), 1.0, rng).ok());
  const Vec2 centre(10, 10);
  std::vector<Vec2> start = crowd.positions();
  for (int i = 0; i < crowd.size(); ++i) {
    // The first goal is the antipode of the start (both areas have radius 0.3).
    EXPECT_LT((crowd.goals()[i] - (2 * centre - start[i])).norm(), 0.7) << i;
  }
  std::vector<int> legs(crowd.size(), 0);
  for (int step = 0; step < 400; ++step) {
    crowd.ComputeVelocities(nullptr, 0.25, rng);
    crowd.Advance(0.25);
    for (int i = 0; i < crowd.size(); ++i) {
      if (crowd.arrivals()[i] > legs[i]) {
        legs[i] = crowd.arrivals()[i];
        // After an odd number of arrivals the pedestrian heads home, after an even number to the antipode.
        const Vec2 expect = legs[i] % 2 == 1 ? start[i] : Vec2(2 * centre - start[i]);
        EXPECT_LT((crowd.goals()[i] - expect).norm(), 0.7) << "pedestrian " << i << " leg " << legs[i];
      }
    }
  }
  for (int i = 0; i < crowd.size(); ++i) EXPECT_GE(legs[i], 2) << "pedestrian " << i << " did not go back and forth";
}

}  // namespace
}  // namespace socnav::ped
