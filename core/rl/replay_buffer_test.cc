#include "core/rl/replay_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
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

// Rewards 1, 2, 3, 4 (observations 10, 11, 12, 13, then 14) with n = 3 and gamma 0.5: the first transition
// enters after the third step, the rest when the episode ends; gamma (1 - terminated) is the bootstrap factor.
TEST(NStepAccumulator, DiscountsAndSumsAndFlushesAtTheEpisodesEnd) {
  const double gamma = 0.5;
  for (bool terminated : {true, false}) {
    ReplayBuffer buffer(16, 1, 1);
    NStepAccumulator acc(3, gamma, 1, 1);
    for (int t = 0; t < 4; ++t) {
      const float obs = 10.0f + t, next = 11.0f + t, action = 0.1f * t, reward = 1.0f + t;
      const bool end = t == 3;
      acc.Push(&obs, &action, reward, &next, end && terminated, end, &buffer);
      EXPECT_EQ(buffer.size(), t < 2 ? 0 : t < 3 ? 1 : 4) << "after step " << t;
    }
    EXPECT_EQ(acc.pending(), 0u);
    struct Want {
      float obs, action, reward, next;
      int steps;
    };
    // Each from its own start, to the episode's last observation 14 at the end.
    const Want want[] = {{10, 0.0f, 1 + 0.5f * 2 + 0.25f * 3, 13, 3},
                         {11, 0.1f, 2 + 0.5f * 3 + 0.25f * 4, 14, 3},
                         {12, 0.2f, 3 + 0.5f * 4, 14, 2},
                         {13, 0.3f, 4, 14, 1}};
    Batch b;
    for (int k = 0; k < 4; ++k) {
      buffer.Get(k, &b);
      EXPECT_EQ(b.obs[0], want[k].obs) << k;
      EXPECT_FLOAT_EQ(b.action[0], want[k].action) << k;
      EXPECT_FLOAT_EQ(b.reward[0], want[k].reward) << k;
      EXPECT_EQ(b.next_obs[0], want[k].next) << k;
      // The first one ends before the episode does: it always bootstraps, three steps on.
      const bool done = k > 0 && terminated;
      const double factor = gamma * (1.0 - b.terminated[0]);
      EXPECT_NEAR(factor, done ? 0.0 : std::pow(gamma, want[k].steps), 1e-7) << k << " terminated " << terminated;
    }
  }
}

// n = 1 adds each transition as it comes, as ReplayBuffer::Add does; the pending steps survive a checkpoint.
TEST(NStepAccumulator, OneStepIsThePlainBufferAndPendingStepsRoundTrip) {
  ReplayBuffer plain(8, 1, 1), via(8, 1, 1);
  NStepAccumulator one(1, 0.9, 1, 1);
  for (int t = 0; t < 5; ++t) {
    const float obs = t, next = t + 1, action = -0.5f, reward = 0.25f * t;
    plain.Add(&obs, &action, reward, &next, t == 4);
    one.Push(&obs, &action, reward, &next, t == 4, t == 4, &via);
  }
  Batch x, y;
  for (int k = 0; k < 5; ++k) {
    plain.Get(k, &x);
    via.Get(k, &y);
    EXPECT_EQ(x.obs, y.obs);
    EXPECT_EQ(x.reward, y.reward);
    EXPECT_EQ(x.next_obs, y.next_obs);
    EXPECT_EQ(x.terminated, y.terminated);
  }
  NStepAccumulator a(4, 0.9, 2, 1), b(4, 0.9, 2, 1);
  ReplayBuffer sink(8, 2, 1);
  const float o[2] = {1, 2}, n[2] = {3, 4}, act = 0.5f;
  a.Push(o, &act, 1.0f, n, false, false, &sink);
  a.Push(n, &act, 2.0f, o, false, false, &sink);
  ASSERT_TRUE(b.LoadState(a.SaveState()).ok());
  EXPECT_EQ(b.pending(), 2u);
  EXPECT_EQ(b.SaveState(), a.SaveState());
  NStepAccumulator narrow(4, 0.9, 3, 1);
  EXPECT_FALSE(narrow.LoadState(a.SaveState()).ok());
}

}  // namespace
}  // namespace socnav::rl
