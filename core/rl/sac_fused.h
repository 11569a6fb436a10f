// FusedSac: the SAC update of sac.h written out by hand (forward and backward of every layer as BLAS GEMMs,
// the element-wise parts as plain loops over flat buffers), with no autograd and no per-tensor dispatch.
// Torch-free. Same math as the libtorch path in sac.cc (the "torch" engine), not the same floating-point
// rounding: both are deterministic with one thread, they are not bit-identical to each other.
//
// Why: at the T1 configuration (batch 128, 2 x 128) libtorch's per-op cost (autograd bookkeeping, Adam and
// Polyak per parameter tensor, features recomputed for every network) is most of an update; here an update is
// its GEMMs plus a few passes over flat buffers (bench_sac prints both beside the GEMM floor).
//
// Parameter storage belongs to the caller (sac.cc, so that torch modules can alias it): one flat float buffer
// per network in torch's registration order (weight out x in row-major, then bias, per Linear):
//   actor:   [conv head], trunk layers, mean head, log_std head;
//   critics: q1 ([conv head], trunk layers, out) then q2, back to back;   targets: q1_target then q2_target;
//   log_alpha: one float.
// The conv head (sac.lidar_head "conv"), when there is one: conv1 (channels x in_channels x 5, bias), conv2
// (channels x channels x 3, bias), linear (conv_features x channels * l2, bias), as torch's Conv1d and Linear
// store them.
// Gradients and Adam moments are owned here, with the same layouts (the moments are what torch's Adam keeps
// per parameter: exp_avg, exp_avg_sq; the step count is shared by a network's parameters).
//
// Both lidar heads are implemented. The "mlp" head has no parameters, so its features are computed once per
// batch for o and once for o'. A conv head is each network's own: every pass of a network computes its
// features, as convolutions lowered to GEMMs (each output position's input window copied into a row, then one
// sgemm per layer), and the critic loss and the actor loss continue their backward passes into it.
// sac.critic_norm "layer" is torch's LayerNorm(width, elementwise_affine = false, eps = 1e-5) after every
// critic trunk Linear, written out here (forward and backward).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <vector>

#include "core/rl/replay_buffer.h"
#include "core/rl/train_config.h"

namespace socnav::rl {

struct NetSpec;
struct UpdateStats;

namespace fused {

// Row-major C (m x n) = alpha op(A) op(B) + beta C through the BLAS that libtorch links (libblas.so.3, OpenBLAS
// here), with its thread setting.
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
          int ldb, float beta, float* c, int ldc);

// One Linear layer's place in a network's flat buffer.
struct Dense {
  int in = 0, out = 0;
  size_t w = 0, b = 0;  // offsets of weight (out x in) and bias (out)
};

// Adam (torch 1.13's formula, betas 0.9 / 0.999, eps 1e-8, no weight decay) over one flat buffer.
struct Adam {
  double lr = 3e-4;
  long step = 0;
  std::vector<float> m, v;  // exp_avg, exp_avg_sq
  void Init(size_t n, double learning_rate);
  void Step(float* params, const float* grads);
};

// A callable taken by reference: no copy, no allocation (an update hands over four pairs of tasks). Valid
// while the callable lives, e.g. a lambda passed straight to Lane::Both.
class TaskRef {
 public:
  template <typename F, typename = std::enable_if_t<!std::is_same_v<std::decay_t<F>, TaskRef>>>
  TaskRef(F&& f)  // NOLINT: implicit, so that lambdas pass as they are
      : obj_(const_cast<void*>(static_cast<const void*>(&f))),
        call_([](void* o) { (*static_cast<std::remove_reference_t<F>*>(o))(); }) {}
  void operator()() const { call_(obj_); }

 private:
  void* obj_;
  void (*call_)(void*);
};

// A second thread that runs one task at a time beside the caller's (FusedSac's two critics).
class Lane {
 public:
  Lane();
  ~Lane();
  // Runs a() here and b() on the lane at the same time; returns when both are done, rethrowing what either
  // threw (a's first).
  void Both(TaskRef a, TaskRef b);

 private:
  struct State;
  std::unique_ptr<State> s_;
};

class FusedSac {
 public:
  FusedSac(const SacConfig& config, const NetSpec& spec);
  ~FusedSac();

  // 1: every part of an update on the calling thread. 2: the two critics' forward and backward passes run
  // side by side, the second on a helper thread (started on first use). Each critic's arithmetic is the same
  // either way, so the update is bit-identical; only its wall-clock differs. May change between updates.
  void set_lanes(int lanes) { lanes_ = lanes; }
  int lanes() const { return lanes_; }

  size_t actor_size() const { return actor_size_; }
  size_t critic_size() const { return critic_size_; }  // one critic; the critics buffer holds two

  // Where the parameters live (the caller's storage, sizes above). Must be called before Update.
  void Bind(float* actor, float* critics, float* targets, float* log_alpha);

  // One update (the four steps of sac.h) on `b`, with eps_next / eps_pi (b.size x 2 each) as the noise.
  UpdateStats Update(const Batch& b, const float* eps_next, const float* eps_pi);

  Adam actor_opt, critic_opt, alpha_opt;

 private:
  // The conv head's shape, as sac.cc's torch modules have it.
  static constexpr int kConv1Kernel = 5, kConv2Kernel = 3, kConvStride = 2;
  // A conv lidar head's place in a network's buffer: conv1 reads windows of 5 of in_ch channels at stride 2
  // (l1 outputs), conv2 windows of 3 of ch channels at stride 2 (l2 outputs), linear the flattened ch x l2.
  // w1 = in_ch * 5 and w2 = ch * 3 are the windows' widths (the rows of col1 and col2), flat = ch * l2.
  struct ConvHead {
    int in_ch = 0, ch = 0, l1 = 0, l2 = 0, w1 = 0, w2 = 0, flat = 0;
    Dense c1, c2, linear;
  };
  struct Net {
    bool conv = false;  // the network has a conv head (its parameters first)
    ConvHead head;
    std::vector<Dense> trunk;
    std::vector<Dense> heads;  // actor: mean, log_std; critic: out
    bool norm = false;         // layer normalisation before every trunk ReLU (sac.critic_norm "layer")
    int width = 0;             // of every trunk layer: sac.hidden (actor), SacConfig::CriticWidth (critics)
  };
  // A conv head's forward activations for one batch, what its backward needs, and that backward's scratch.
  // Row-major: col1 (n l1 x in_ch 5), h1 (n l1 x ch, post-ReLU), col2 (n l2 x ch 3), h2 (n l2 x ch),
  // flat (n x ch l2, channel-major as torch flattens), hf (n x features, post-ReLU).
  struct HeadActs {
    std::vector<float> col1, h1, col2, h2, flat, hf;
    std::vector<float> dhf, dflat, dz2, dcol2, dh1;
  };
  // A trunk's activations for one batch: h[l] = post-ReLU of layer l; with the norm also u[l] = the
  // normalised pre-activation and inv_std[l] (n) = 1 / sqrt(var + eps) of each row, which its backward needs.
  struct Acts {
    std::vector<std::vector<float>> h, u, inv_std;
  };
  // The mlp head's features (n x feat_dim_) of obs (n x obs_dim_).
  void Features(const float* obs, int n, float* feat) const;
  // The conv head's input channels (n x in_ch * lidar_beams_) of obs: the current ranges, the previous frames',
  // then the near features of each.
  void ConvInput(const float* obs, int n, float* in) const;
  // A conv network's features (n x feat_dim_) of obs, `in` its ConvInput; keeps the activations in ha.
  void ConvFeatures(const Net& net, const float* p, const float* obs, const float* in, int n, HeadActs& ha,
                    float* feat) const;
  // Back from dfeat (n x feat_dim_, the gradient at the features; only the head's columns are read) into the
  // head's parameters' gradient in g.
  void ConvBackward(const Net& net, const float* p, float* g, const float* dfeat, int n, HeadActs& ha) const;
  // Trunk forward from features (n x F) [and actions (n x 2) for a critic].
  void TrunkForward(const Net& net, const float* p, const float* feat, const float* act, int n, Acts& hs) const;
  void CriticForward(const float* p, const float* feat, const float* act, int n, Acts& hs, float* q) const;
  // Back from dq (n) through a critic whose activations are hs; writes dW into g when g != nullptr, dq/da into
  // da (n x 2) when da != nullptr, and dq/dfeatures into dfeat (n x feat_dim_) when dfeat != nullptr.
  // dh, dh2: that critic's own scratch (n x width).
  void CriticBackward(const float* p, float* g, const float* feat, const float* act, int n, const Acts& hs,
                      const float* dq, float* da, float* dfeat, std::vector<float>& dh,
                      std::vector<float>& dh2) const;
  // dh (n x width), the gradient at layer l's output, becomes the gradient at its pre-activation: the
  // ReLU's mask, then with the norm its backward.
  void TrunkLayerBackward(const Net& net, const Acts& hs, size_t l, int n, float* dh) const;
  // a() and b(), side by side when lanes_ is 2.
  void Both(TaskRef a, TaskRef b);

  SacConfig config_;
  // A row is obs_dim_ floats: the actor's observation (actor_in_) then the critic state. Features are
  // [actor features (feat_actor_), critic state] (feat_dim_): the actor's first layer reads the first part.
  // The previous lidar frames (frames_ of them) are the actor part's last frames_ * lidar_beams_ floats, from
  // history_. The conv head's features are the actor features' columns [conv_col_, feat_actor_).
  int obs_dim_, actor_in_, lidar_offset_, lidar_beams_, frames_, history_, feat_actor_ = 0, feat_dim_ = 0,
      conv_col_ = 0;
  float near_inv_ = 0;  // -1 / near_scale (observation units); 0: no near features
  Net actor_net_, critic_net_;
  size_t actor_size_ = 0, critic_size_ = 0;
  float *actor_ = nullptr, *critics_ = nullptr, *targets_ = nullptr, *log_alpha_ = nullptr;
  std::vector<float> actor_grad_, critic_grad_, alpha_grad_;
  // Scratch, sized for the last batch size.
  int batch_ = 0;
  std::vector<float> feat_o_, feat_n_, mean_, raw_, a_, logp_, u_, y_, q1_, q2_, dq1_, dq2_, da_, da2_, gmean_,
      graw_, dh_, dh2_, dh_b_, dh2_b_;
  Acts hs_a_, hs_1_, hs_2_;
  // Conv head only: the input channels of o and o', each network pass's features (actor, critic 1, critic 2),
  // the head activations, and the gradients at the features.
  std::vector<float> in_o_, in_n_, feat_a_, feat_1_, feat_2_, dfeat_a_, dfeat_1_, dfeat_2_;
  HeadActs ha_a_, ha_1_, ha_2_;
  int lanes_ = 1;
  std::unique_ptr<Lane> lane_;
};

}  // namespace fused
}  // namespace socnav::rl
