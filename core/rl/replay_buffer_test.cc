#include "core/rl/replay_buffer.h"

#include <gtest/gtest.h>

#include <set>
#include <sstream>

namespace socnav::rl {
namespace {

// Transition k has obs = (k, -k), action = (k/10), reward = k, next_obs = (k+1, -k-1), terminated = k odd.
void AddTransition(ReplayBuffer& b, int k) {
  float obs[2] = {float(k), float(-k)}, next[2] = {float(k + 1), float(-k - 1)}, act[1] = {k / 10.0f};
  b.Add(obs, act, float(k), next, k % 2 == 1);
}

TEST(ReplayBuffer, WrapsAroundOverwritingTheOldest) {
  ReplayBuffer b(5, 2, 1);
  for (int k = 0; k < 3; ++k) AddTransition(b, k);
  EXPECT_EQ(b.size(), 3);
  EXPECT_EQ(b.OldestSlot(), 0);
  for (int k = 3; k < 12; ++k) AddTransition(b, k);
  EXPECT_EQ(b.size(), 5);
  EXPECT_EQ(b.added(), 12);
  // Holds 7..11, oldest first from OldestSlot().
  Batch one;
  for (int i = 0; i < 5; ++i) {
    b.Get((b.OldestSlot() + i) % b.capacity(), &one);
    const int k = 7 + i;
    EXPECT_EQ(one.obs[0], float(k));
    EXPECT_EQ(one.obs[1], float(-k));
    EXPECT_EQ(one.next_obs[0], float(k + 1));
    EXPECT_EQ(one.action[0], k / 10.0f);
    EXPECT_EQ(one.reward[0], float(k));
    EXPECT_EQ(one.terminated[0], k % 2 == 1 ? 1.0f : 0.0f);
  }
}

TEST(ReplayBuffer, SamplesOnlyStoredTransitionsUniformlyAndKeepsRowsTogether) {
  ReplayBuffer b(8, 2, 1);
  for (int k = 0; k < 11; ++k) AddTransition(b, k);  // holds 3..10
  Rng rng(42);
  Batch batch;
  std::vector<int> hits(11, 0);
  for (int round = 0; round < 400; ++round) {
    b.Sample(32, rng, &batch);
    ASSERT_EQ(batch.size, 32);
    for (int r = 0; r < batch.size; ++r) {
      const int k = static_cast<int>(batch.reward[r]);
      ASSERT_GE(k, 3);
      ASSERT_LE(k, 10);
      // The row's fields all belong to the same transition.
      EXPECT_EQ(batch.obs[2 * r], float(k));
      EXPECT_EQ(batch.next_obs[2 * r + 1], float(-k - 1));
      EXPECT_EQ(batch.action[r], k / 10.0f);
      EXPECT_EQ(batch.terminated[r], k % 2 == 1 ? 1.0f : 0.0f);
      ++hits[k];
    }
  }
  // 12800 draws over 8 transitions: 1600 each expected, sd 37; allow 5 sd.
  for (int k = 3; k <= 10; ++k) EXPECT_NEAR(hits[k], 1600, 190) << "transition " << k;
}

TEST(ReplayBuffer, SaveLoadRoundTripGivesTheSameSamples) {
  ReplayBuffer a(6, 2, 1);
  for (int k = 0; k < 9; ++k) AddTransition(a, k);
  std::stringstream ss;
  ASSERT_TRUE(a.Save(ss).ok());
  ReplayBuffer b(6, 2, 1);
  ASSERT_TRUE(b.Load(ss).ok());
  EXPECT_EQ(b.size(), a.size());
  EXPECT_EQ(b.added(), a.added());
  Rng ra(7), rb(7);
  Batch x, y;
  a.Sample(16, ra, &x);
  b.Sample(16, rb, &y);
  EXPECT_EQ(x.obs, y.obs);
  EXPECT_EQ(x.reward, y.reward);
  // Continues the ring at the same place.
  AddTransition(a, 9);
  AddTransition(b, 9);
  a.Get(a.OldestSlot(), &x);
  b.Get(b.OldestSlot(), &y);
  EXPECT_EQ(x.reward, y.reward);

  ReplayBuffer wrong(7, 2, 1);
  std::stringstream ss2;
  ASSERT_TRUE(a.Save(ss2).ok());
  Status s = wrong.Load(ss2);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("capacity"), std::string::npos);
}

}  // namespace
}  // namespace socnav::rl
