#include "core/rl/sac_fused.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#include <omp.h>

#include "core/rl/sac.h"

extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
                       const float* alpha, const float* a, const int* lda, const float* b, const int* ldb,
                       const float* beta, float* c, const int* ldc);

namespace socnav::rl::fused {

void Gemm(bool trans_a, bool trans_b, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
          int ldb, float beta, float* c, int ldc) {
  // Row-major C = op(A) op(B) is column-major C^T = op(B)^T op(A)^T: the same buffers, operands swapped.
  const char ta = trans_a ? 'T' : 'N', tb = trans_b ? 'T' : 'N';
  sgemm_(&tb, &ta, &n, &m, &k, &alpha, b, &ldb, a, &lda, &beta, c, &ldc);
}

namespace {

// The element-wise passes over whole buffers: compiled for AVX2 as well where the CPU has it (chosen at load
// time; the result on one machine is always the same).
#define SOCNAV_VECTOR_LOOP __attribute__((target_clones("avx2", "default")))

SOCNAV_VECTOR_LOOP void AdamLoop(size_t n, float* p, const float* g, float* m, float* v, float b1, float c1, float b2,
                                 float c2, float inv_sqrt_bc2, float eps, float neg_step) {
  for (size_t i = 0; i < n; ++i) {
    m[i] = m[i] * b1 + g[i] * c1;
    v[i] = v[i] * b2 + c2 * g[i] * g[i];
    const float denom = std::sqrt(v[i]) * inv_sqrt_bc2 + eps;
    p[i] = p[i] + neg_step * m[i] / denom;
  }
}

SOCNAV_VECTOR_LOOP void PolyakLoop(size_t n, float* t, const float* s, float keep, float tau) {
  for (size_t i = 0; i < n; ++i) t[i] = t[i] * keep + tau * s[i];
}

// y (n x out) += bias, then ReLU if asked.
SOCNAV_VECTOR_LOOP void BiasAct(float* y, const float* bias, int n, int out, bool relu) {
  for (int r = 0; r < n; ++r) {
    float* row = y + static_cast<size_t>(r) * out;
    if (relu) {
      for (int o = 0; o < out; ++o) row[o] = std::max(row[o] + bias[o], 0.0f);
    } else {
      for (int o = 0; o < out; ++o) row[o] += bias[o];
    }
  }
}

// db (out) = column sums of dy (n x out).
SOCNAV_VECTOR_LOOP void ColSum(const float* dy, int n, int out, float* db) {
  std::fill(db, db + out, 0.0f);
  for (int r = 0; r < n; ++r) {
    const float* row = dy + static_cast<size_t>(r) * out;
    for (int o = 0; o < out; ++o) db[o] += row[o];
  }
}

// dh *= (h > 0): the ReLU's backward, h its output.
SOCNAV_VECTOR_LOOP void ReluMask(float* dh, const float* h, size_t n) {
  for (size_t i = 0; i < n; ++i) dh[i] = h[i] > 0.0f ? dh[i] : 0.0f;
}

// Sums in eight interleaved partial sums, added at the end: a fixed order (so the same on every machine)
// that the compiler can keep in one vector register.
SOCNAV_VECTOR_LOOP inline float Sum8(const float* x, int n) {
  float p[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) p[k] += x[i + k];
  float s = ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]));
  for (; i < n; ++i) s += x[i];
  return s;
}
SOCNAV_VECTOR_LOOP inline float SqDevSum8(const float* x, float mean, int n) {
  float p[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) p[k] += (x[i + k] - mean) * (x[i + k] - mean);
  float s = ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]));
  for (; i < n; ++i) s += (x[i] - mean) * (x[i] - mean);
  return s;
}
SOCNAV_VECTOR_LOOP inline float Dot8(const float* x, const float* y, int n) {
  float p[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) p[k] += x[i + k] * y[i + k];
  float s = ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]));
  for (; i < n; ++i) s += x[i] * y[i];
  return s;
}

// Row by row over z (n x out): u = (z - mean) / sqrt(var + eps) (torch's LayerNorm without scale or shift:
// the biased variance, eps 1e-5), h = max(u, 0), inv_std = 1 / sqrt(var + eps). u may be z (in place).
SOCNAV_VECTOR_LOOP void LayerNormRelu(const float* z, int n, int out, float* u, float* h, float* inv_std) {
  const float inv_out = 1.0f / static_cast<float>(out);
  for (int r = 0; r < n; ++r) {
    const float* zr = z + static_cast<size_t>(r) * out;
    float* ur = u + static_cast<size_t>(r) * out;
    float* hr = h + static_cast<size_t>(r) * out;
    const float mean = Sum8(zr, out) * inv_out;
    const float inv = 1.0f / std::sqrt(SqDevSum8(zr, mean, out) * inv_out + 1e-5f);
    for (int o = 0; o < out; ++o) {
      ur[o] = (zr[o] - mean) * inv;
      hr[o] = std::max(ur[o], 0.0f);
    }
    inv_std[r] = inv;
  }
}

// The backward of LayerNormRelu's normalisation, in place: du (n x out), the gradient at u, becomes the
// gradient at z: inv_std (du - mean(du) - u mean(du u)), row by row.
SOCNAV_VECTOR_LOOP void LayerNormBackward(float* du, const float* u, const float* inv_std, int n, int out) {
  const float inv_out = 1.0f / static_cast<float>(out);
  for (int r = 0; r < n; ++r) {
    float* dr = du + static_cast<size_t>(r) * out;
    const float* ur = u + static_cast<size_t>(r) * out;
    const float mean_d = Sum8(dr, out) * inv_out, mean_du = Dot8(dr, ur, out) * inv_out, k = inv_std[r];
    for (int o = 0; o < out; ++o) dr[o] = k * (dr[o] - mean_d - ur[o] * mean_du);
  }
}

float Softplus(float x) { return x > 20.0f ? x : std::log1p(std::exp(x)); }

}  // namespace

void Adam::Init(size_t n, double learning_rate) {
  lr = learning_rate;
  step = 0;
  m.assign(n, 0.0f);
  v.assign(n, 0.0f);
}

void Adam::Step(float* params, const float* grads) {
  ++step;
  const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  const double bc1 = 1.0 - std::pow(beta1, static_cast<double>(step));
  const double bc2 = 1.0 - std::pow(beta2, static_cast<double>(step));
  AdamLoop(m.size(), params, grads, m.data(), v.data(), static_cast<float>(beta1), static_cast<float>(1.0 - beta1),
           static_cast<float>(beta2), static_cast<float>(1.0 - beta2), static_cast<float>(1.0 / std::sqrt(bc2)),
           static_cast<float>(eps), static_cast<float>(-lr / bc1));
}

FusedSac::FusedSac(const SacConfig& c, const NetSpec& s)
    : config_(c),
      obs_dim_(s.obs_dim),
      actor_in_(s.actor_dim()),
      lidar_offset_(s.lidar_offset),
      lidar_beams_(s.lidar_beams),
      frames_(s.lidar_history),
      history_(s.actor_dim() - s.lidar_history * s.lidar_beams) {
  const double near_scale = c.lidar_near / s.lidar_range;
  near_inv_ = near_scale > 0.0 ? static_cast<float>(-1.0 / near_scale) : 0.0f;
  const bool conv = c.lidar_head == "conv";
  ConvHead head;
  if (conv) {
    head.in_ch = (1 + frames_) * (near_scale > 0.0 ? 2 : 1);
    head.ch = c.conv_channels;
    head.l1 = (lidar_beams_ - kConv1Kernel) / kConvStride + 1;
    head.l2 = (head.l1 - kConv2Kernel) / kConvStride + 1;
    head.w1 = head.in_ch * kConv1Kernel;
    head.w2 = head.ch * kConv2Kernel;
    head.flat = head.ch * head.l2;
    conv_col_ = actor_in_ - (1 + frames_) * lidar_beams_;
    feat_actor_ = conv_col_ + c.conv_features;
  } else {
    feat_actor_ = actor_in_ + (near_scale > 0.0 ? lidar_beams_ : 0);
  }
  feat_dim_ = feat_actor_ + (obs_dim_ - actor_in_);
  auto layout = [&](Net& net, int in, int width, const std::vector<int>& heads) {
    size_t off = 0;
    auto add = [&](int i, int o) {
      Dense d{i, o, off, off + static_cast<size_t>(i) * o};
      off = d.b + o;
      return d;
    };
    if (conv) {
      net.conv = true;
      net.head = head;
      net.head.c1 = add(head.w1, head.ch);
      net.head.c2 = add(head.w2, head.ch);
      net.head.linear = add(head.flat, c.conv_features);
    }
    net.width = width;
    for (int l = 0; l < c.hidden_layers; ++l) net.trunk.push_back(add(l == 0 ? in : width, width));
    for (int h : heads) net.heads.push_back(add(width, h));
    return off;
  };
  actor_size_ = layout(actor_net_, feat_actor_, c.hidden, {kActDim, kActDim});
  critic_size_ = layout(critic_net_, feat_dim_ + kActDim, c.CriticWidth(), {1});
  critic_net_.norm = c.critic_norm == "layer";
  actor_grad_.assign(actor_size_, 0.0f);
  critic_grad_.assign(2 * critic_size_, 0.0f);
  alpha_grad_.assign(1, 0.0f);
  actor_opt.Init(actor_size_, c.actor_lr);
  critic_opt.Init(2 * critic_size_, c.critic_lr);
  alpha_opt.Init(1, c.alpha_lr);
}

void FusedSac::Bind(float* actor, float* critics, float* targets, float* log_alpha) {
  actor_ = actor;
  critics_ = critics;
  targets_ = targets;
  log_alpha_ = log_alpha;
}

void FusedSac::Features(const float* obs, int n, float* feat) const {
  const int d = obs_dim_, a = actor_in_, f = feat_dim_;
  for (int r = 0; r < n; ++r) {
    const float* o = obs + static_cast<size_t>(r) * d;
    float* x = feat + static_cast<size_t>(r) * f;
    std::copy(o, o + a, x);
    if (feat_actor_ > a) {
      const float* lidar = o + lidar_offset_;
      for (int i = 0; i < lidar_beams_; ++i) x[a + i] = std::exp(lidar[i] * near_inv_);
    }
    std::copy(o + a, o + d, x + feat_actor_);  // the critic state (none without sac.critic_pedestrians)
  }
}

void FusedSac::ConvInput(const float* obs, int n, float* in) const {
  const int beams = lidar_beams_, width = actor_net_.head.in_ch * beams, span = (1 + frames_) * beams;
  for (int r = 0; r < n; ++r) {
    const float* o = obs + static_cast<size_t>(r) * obs_dim_;
    float* x = in + static_cast<size_t>(r) * width;
    std::copy(o + lidar_offset_, o + lidar_offset_ + beams, x);
    std::copy(o + history_, o + history_ + span - beams, x + beams);
    if (width > span) {
      for (int i = 0; i < span; ++i) x[span + i] = std::exp(x[i] * near_inv_);
    }
  }
}

void FusedSac::ConvFeatures(const Net& net, const float* p, const float* obs, const float* in, int n, HeadActs& ha,
                            float* feat) const {
  const ConvHead& c = net.head;
  const int beams = lidar_beams_, cin = c.in_ch, ch = c.ch, l1 = c.l1, l2 = c.l2, nf = c.linear.out;
  const int w1 = c.w1, w2 = c.w2, flat = c.flat, rows1 = n * l1, rows2 = n * l2;
  ha.col1.resize(static_cast<size_t>(rows1) * w1);
  ha.h1.resize(static_cast<size_t>(rows1) * ch);
  ha.col2.resize(static_cast<size_t>(rows2) * w2);
  ha.h2.resize(static_cast<size_t>(rows2) * ch);
  ha.flat.resize(static_cast<size_t>(n) * flat);
  ha.hf.resize(static_cast<size_t>(n) * nf);
  // conv1: each output position's window of every input channel is a row of col1 (in the weight's order:
  // channel, then tap).
  for (int r = 0; r < n; ++r) {
    const float* x = in + static_cast<size_t>(r) * cin * beams;
    for (int t = 0; t < l1; ++t) {
      float* col = ha.col1.data() + (static_cast<size_t>(r) * l1 + t) * w1;
      for (int i = 0; i < cin; ++i) {
        const float* src = x + static_cast<size_t>(i) * beams + t * kConvStride;
        std::copy(src, src + kConv1Kernel, col + i * kConv1Kernel);
      }
    }
  }
  Gemm(false, true, rows1, ch, w1, 1.0f, ha.col1.data(), w1, p + c.c1.w, w1, 0.0f, ha.h1.data(), ch);
  BiasAct(ha.h1.data(), p + c.c1.b, rows1, ch, true);
  // conv2 over h1 (position-major: n l1 x ch).
  for (int r = 0; r < n; ++r) {
    for (int t = 0; t < l2; ++t) {
      float* col = ha.col2.data() + (static_cast<size_t>(r) * l2 + t) * w2;
      const float* src = ha.h1.data() + (static_cast<size_t>(r) * l1 + t * kConvStride) * ch;
      for (int i = 0; i < ch; ++i)
        for (int k = 0; k < kConv2Kernel; ++k) col[i * kConv2Kernel + k] = src[k * ch + i];
    }
  }
  Gemm(false, true, rows2, ch, w2, 1.0f, ha.col2.data(), w2, p + c.c2.w, w2, 0.0f, ha.h2.data(), ch);
  BiasAct(ha.h2.data(), p + c.c2.b, rows2, ch, true);
  // Flattened channel-major, then the linear layer.
  for (int r = 0; r < n; ++r) {
    const float* src = ha.h2.data() + static_cast<size_t>(r) * l2 * ch;
    float* dst = ha.flat.data() + static_cast<size_t>(r) * flat;
    for (int t = 0; t < l2; ++t)
      for (int i = 0; i < ch; ++i) dst[i * l2 + t] = src[t * ch + i];
  }
  Gemm(false, true, n, nf, flat, 1.0f, ha.flat.data(), flat, p + c.linear.w, flat, 0.0f, ha.hf.data(), nf);
  BiasAct(ha.hf.data(), p + c.linear.b, n, nf, true);
  // [observation before the lidar, observation between it and the previous frames, lidar features, critic
  // state].
  const int after = history_ - lidar_offset_ - beams;
  for (int r = 0; r < n; ++r) {
    const float* o = obs + static_cast<size_t>(r) * obs_dim_;
    float* x = feat + static_cast<size_t>(r) * feat_dim_;
    std::copy(o, o + lidar_offset_, x);
    std::copy(o + lidar_offset_ + beams, o + lidar_offset_ + beams + after, x + lidar_offset_);
    const float* h = ha.hf.data() + static_cast<size_t>(r) * nf;
    std::copy(h, h + nf, x + conv_col_);
    std::copy(o + actor_in_, o + obs_dim_, x + feat_actor_);
  }
}

void FusedSac::ConvBackward(const Net& net, const float* p, float* g, const float* dfeat, int n, HeadActs& ha) const {
  const ConvHead& c = net.head;
  const int ch = c.ch, l1 = c.l1, l2 = c.l2, nf = c.linear.out, f = feat_dim_;
  const int w1 = c.w1, w2 = c.w2, flat = c.flat, rows1 = n * l1, rows2 = n * l2;
  ha.dhf.resize(static_cast<size_t>(n) * nf);
  ha.dflat.resize(static_cast<size_t>(n) * flat);
  ha.dz2.resize(static_cast<size_t>(rows2) * ch);
  ha.dcol2.resize(static_cast<size_t>(rows2) * w2);
  ha.dh1.assign(static_cast<size_t>(rows1) * ch, 0.0f);
  for (int r = 0; r < n; ++r) {
    const float* src = dfeat + static_cast<size_t>(r) * f + conv_col_;
    std::copy(src, src + nf, ha.dhf.data() + static_cast<size_t>(r) * nf);
  }
  ReluMask(ha.dhf.data(), ha.hf.data(), ha.dhf.size());
  Gemm(true, false, nf, flat, n, 1.0f, ha.dhf.data(), nf, ha.flat.data(), flat, 0.0f, g + c.linear.w, flat);
  ColSum(ha.dhf.data(), n, nf, g + c.linear.b);
  Gemm(false, false, n, flat, nf, 1.0f, ha.dhf.data(), nf, p + c.linear.w, flat, 0.0f, ha.dflat.data(), flat);
  // Back to conv2's position-major output, through its ReLU.
  for (int r = 0; r < n; ++r) {
    const float* src = ha.dflat.data() + static_cast<size_t>(r) * flat;
    float* dst = ha.dz2.data() + static_cast<size_t>(r) * l2 * ch;
    for (int t = 0; t < l2; ++t)
      for (int i = 0; i < ch; ++i) dst[t * ch + i] = src[i * l2 + t];
  }
  ReluMask(ha.dz2.data(), ha.h2.data(), ha.dz2.size());
  Gemm(true, false, ch, w2, rows2, 1.0f, ha.dz2.data(), ch, ha.col2.data(), w2, 0.0f, g + c.c2.w, w2);
  ColSum(ha.dz2.data(), rows2, ch, g + c.c2.b);
  Gemm(false, false, rows2, w2, ch, 1.0f, ha.dz2.data(), ch, p + c.c2.w, w2, 0.0f, ha.dcol2.data(), w2);
  // Each window's gradient back onto the h1 positions it read (the windows overlap: summed).
  for (int r = 0; r < n; ++r) {
    for (int t = 0; t < l2; ++t) {
      const float* col = ha.dcol2.data() + (static_cast<size_t>(r) * l2 + t) * w2;
      float* dst = ha.dh1.data() + (static_cast<size_t>(r) * l1 + t * kConvStride) * ch;
      for (int i = 0; i < ch; ++i)
        for (int k = 0; k < kConv2Kernel; ++k) dst[k * ch + i] += col[i * kConv2Kernel + k];
    }
  }
  ReluMask(ha.dh1.data(), ha.h1.data(), ha.dh1.size());
  Gemm(true, false, ch, w1, rows1, 1.0f, ha.dh1.data(), ch, ha.col1.data(), w1, 0.0f, g + c.c1.w, w1);
  ColSum(ha.dh1.data(), rows1, ch, g + c.c1.b);
}

void FusedSac::TrunkForward(const Net& net, const float* p, const float* feat, const float* act, int n,
                            Acts& acts) const {
  const int h = net.width, f = feat_dim_;
  const size_t layers = net.trunk.size();
  // Without the norm the layers write their post-ReLU output straight into h; with it, z goes into u's
  // buffer first and is normalised from there into u and h.
  auto& hs = net.norm ? acts.u : acts.h;
  acts.h.resize(layers);
  if (net.norm) {
    acts.u.resize(layers);
    acts.inv_std.resize(layers);
  }
  for (size_t l = 0; l < layers; ++l) {
    const Dense& d = net.trunk[l];
    acts.h[l].resize(static_cast<size_t>(n) * h);
    hs[l].resize(static_cast<size_t>(n) * h);
    if (l == 0) {
      // The first layer reads [features, action] without building it: the weight's column blocks. The actor
      // reads the first feat_actor_ columns of the features (all but the critic state).
      const int k = act ? f : feat_actor_;
      Gemm(false, true, n, h, k, 1.0f, feat, f, p + d.w, d.in, 0.0f, hs[0].data(), h);
      if (act) Gemm(false, true, n, h, kActDim, 1.0f, act, kActDim, p + d.w + f, d.in, 1.0f, hs[0].data(), h);
    } else {
      Gemm(false, true, n, h, h, 1.0f, acts.h[l - 1].data(), h, p + d.w, h, 0.0f, hs[l].data(), h);
    }
    BiasAct(hs[l].data(), p + d.b, n, h, !net.norm);
    if (net.norm) {
      acts.inv_std[l].resize(n);
      // In place on u: each element is read before it is written.
      LayerNormRelu(acts.u[l].data(), n, h, acts.u[l].data(), acts.h[l].data(), acts.inv_std[l].data());
    }
  }
}

void FusedSac::TrunkLayerBackward(const Net& net, const Acts& acts, size_t l, int n, float* dh) const {
  const int h = net.width;
  ReluMask(dh, acts.h[l].data(), static_cast<size_t>(n) * h);
  if (net.norm) LayerNormBackward(dh, acts.u[l].data(), acts.inv_std[l].data(), n, h);
}

void FusedSac::CriticForward(const float* p, const float* feat, const float* act, int n, Acts& hs, float* q) const {
  TrunkForward(critic_net_, p, feat, act, n, hs);
  const Dense& out = critic_net_.heads[0];
  const int h = critic_net_.width;
  Gemm(false, true, n, 1, h, 1.0f, hs.h.back().data(), h, p + out.w, h, 0.0f, q, 1);
  BiasAct(q, p + out.b, n, 1, false);
}

void FusedSac::CriticBackward(const float* p, float* g, const float* feat, const float* act, int n, const Acts& hs,
                              const float* dq, float* da, float* dfeat, std::vector<float>& dh,
                              std::vector<float>& dh2) const {
  const int h = critic_net_.width, f = feat_dim_;
  const Dense& out = critic_net_.heads[0];
  const size_t nh = static_cast<size_t>(n) * h;
  dh.resize(nh);
  dh2.resize(nh);
  if (g) {
    Gemm(true, false, 1, h, n, 1.0f, dq, 1, hs.h.back().data(), h, 0.0f, g + out.w, h);
    ColSum(dq, n, 1, g + out.b);
  }
  Gemm(false, false, n, h, 1, 1.0f, dq, 1, p + out.w, h, 0.0f, dh.data(), h);
  TrunkLayerBackward(critic_net_, hs, critic_net_.trunk.size() - 1, n, dh.data());
  for (size_t l = critic_net_.trunk.size(); l-- > 0;) {
    const Dense& d = critic_net_.trunk[l];
    if (l > 0) {
      if (g) {
        Gemm(true, false, h, h, n, 1.0f, dh.data(), h, hs.h[l - 1].data(), h, 0.0f, g + d.w, h);
        ColSum(dh.data(), n, h, g + d.b);
      }
      Gemm(false, false, n, h, h, 1.0f, dh.data(), h, p + d.w, h, 0.0f, dh2.data(), h);
      TrunkLayerBackward(critic_net_, hs, l - 1, n, dh2.data());
      dh.swap(dh2);
    } else {
      if (g) {
        Gemm(true, false, h, f, n, 1.0f, dh.data(), h, feat, f, 0.0f, g + d.w, d.in);
        Gemm(true, false, h, kActDim, n, 1.0f, dh.data(), h, act, kActDim, 0.0f, g + d.w + f, d.in);
        ColSum(dh.data(), n, h, g + d.b);
      }
      if (da) Gemm(false, false, n, kActDim, h, 1.0f, dh.data(), h, p + d.w + f, d.in, 0.0f, da, kActDim);
      if (dfeat) Gemm(false, false, n, f, h, 1.0f, dh.data(), h, p + d.w, d.in, 0.0f, dfeat, f);
    }
  }
}

struct Lane::State {
  std::mutex mu;
  std::condition_variable cv;
  const TaskRef* task = nullptr;  // set: the lane runs it
  bool done = false, quit = false;
  std::exception_ptr error;  // what the task threw, rethrown by Both on the caller's thread
  std::thread thread;
};

Lane::Lane() : s_(std::make_unique<State>()) {
  // The lane's BLAS calls use the caller's OpenMP thread count (the ICV is per thread).
  const int threads = omp_get_max_threads();
  s_->thread = std::thread([s = s_.get(), threads] {
    omp_set_num_threads(threads);
    std::unique_lock<std::mutex> lock(s->mu);
    for (;;) {
      s->cv.wait(lock, [s] { return s->task != nullptr || s->quit; });
      if (s->quit) return;
      const TaskRef* task = s->task;
      lock.unlock();
      std::exception_ptr error;
      try {
        (*task)();
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      s->error = error;
      s->task = nullptr;
      s->done = true;
      s->cv.notify_all();
    }
  });
}

Lane::~Lane() {
  {
    std::lock_guard<std::mutex> lock(s_->mu);
    s_->quit = true;
  }
  s_->cv.notify_all();
  s_->thread.join();
}

void Lane::Both(TaskRef a, TaskRef b) {
  {
    std::lock_guard<std::mutex> lock(s_->mu);
    s_->task = &b;
    s_->done = false;
  }
  s_->cv.notify_all();
  std::exception_ptr error;
  try {
    a();
  } catch (...) {
    error = std::current_exception();
  }
  std::unique_lock<std::mutex> lock(s_->mu);
  s_->cv.wait(lock, [this] { return s_->done; });
  if (!error) error = s_->error;
  if (error) std::rethrow_exception(error);
}

FusedSac::~FusedSac() = default;

void FusedSac::Both(TaskRef a, TaskRef b) {
  if (lanes_ < 2) {
    a();
    b();
    return;
  }
  if (!lane_) lane_ = std::make_unique<Lane>();
  lane_->Both(a, b);
}

UpdateStats FusedSac::Update(const Batch& b, const float* eps_next, const float* eps_pi) {
  assert(actor_ && critics_ && targets_ && log_alpha_);
  const int n = b.size, h = actor_net_.width;  // the actor's width (the critics' is theirs: CriticForward)
  const size_t n2 = static_cast<size_t>(n) * kActDim;
  const bool conv = actor_net_.conv;
  const size_t nf = static_cast<size_t>(n) * feat_dim_;
  if (n != batch_) {
    batch_ = n;
    if (conv) {
      const size_t nin = static_cast<size_t>(n) * actor_net_.head.in_ch * lidar_beams_;
      in_o_.resize(nin);
      in_n_.resize(nin);
      for (auto* v : {&feat_a_, &feat_1_, &feat_2_, &dfeat_a_, &dfeat_1_, &dfeat_2_}) v->resize(nf);
    } else {
      feat_o_.resize(nf);
      feat_n_.resize(nf);
    }
    for (auto* v : {&mean_, &raw_, &a_, &u_, &da_, &da2_, &gmean_, &graw_}) v->resize(n2);
    for (auto* v : {&logp_, &y_, &q1_, &q2_, &dq1_, &dq2_}) v->resize(n);
  }
  const float lo = static_cast<float>(config_.log_std_min);
  const float half_range = static_cast<float>(0.5 * (config_.log_std_max - config_.log_std_min));
  const float half_log_2pi = static_cast<float>(0.5 * std::log(2.0 * M_PI));
  const float log2 = static_cast<float>(std::log(2.0));
  const Dense& mean_head = actor_net_.heads[0];
  const Dense& std_head = actor_net_.heads[1];
  // Actor forward on feat -> mean_, raw_ (pre-tanh log std), then a_ = tanh(u_) and logp_ for eps.
  auto actor_sample = [&](const float* feat, const float* eps) {
    TrunkForward(actor_net_, actor_, feat, nullptr, n, hs_a_);
    const float* hl = hs_a_.h.back().data();
    Gemm(false, true, n, kActDim, h, 1.0f, hl, h, actor_ + mean_head.w, h, 0.0f, mean_.data(), kActDim);
    BiasAct(mean_.data(), actor_ + mean_head.b, n, kActDim, false);
    Gemm(false, true, n, kActDim, h, 1.0f, hl, h, actor_ + std_head.w, h, 0.0f, raw_.data(), kActDim);
    BiasAct(raw_.data(), actor_ + std_head.b, n, kActDim, false);
    for (int r = 0; r < n; ++r) {
      float lp = 0.0f;
      for (int k = 0; k < kActDim; ++k) {
        const size_t i = static_cast<size_t>(r) * kActDim + k;
        const float ls = lo + half_range * (std::tanh(raw_[i]) + 1.0f);
        const float u = mean_[i] + std::exp(ls) * eps[i];
        u_[i] = u;
        a_[i] = std::tanh(u);
        const float normal = -0.5f * eps[i] * eps[i] - ls - half_log_2pi;
        const float log_det = 2.0f * (log2 - u - Softplus(-2.0f * u));
        lp += normal - log_det;
      }
      logp_[r] = lp;
    }
  };

  // Features of o (next = false) or o' for the network with parameters p: the mlp head's, computed once per
  // batch, or the conv head's, computed here into `own` with its activations in ha.
  const float* obs = b.obs.data();
  const float* next_obs = b.next_obs.data();
  auto features = [&](const Net& net, const float* p, bool next, HeadActs& ha, std::vector<float>& own) {
    if (!conv) return next ? feat_n_.data() : feat_o_.data();
    ConvFeatures(net, p, next ? next_obs : obs, next ? in_n_.data() : in_o_.data(), n, ha, own.data());
    return own.data();
  };
  if (conv) {
    ConvInput(obs, n, in_o_.data());
    ConvInput(next_obs, n, in_n_.data());
  } else {
    Features(obs, n, feat_o_.data());
    Features(next_obs, n, feat_n_.data());
  }
  const float alpha = std::exp(*log_alpha_);
  UpdateStats st;
  const float* q2_target = targets_ + critic_size_;
  float* q2 = critics_ + critic_size_;
  float* q2_grad = critic_grad_.data() + critic_size_;

  // 1. Target y from the target critics at (o', a' ~ pi(.|o')); nothing here needs a gradient.
  actor_sample(features(actor_net_, actor_, true, ha_a_, feat_a_), eps_next);
  Both(
      [&] {
        CriticForward(targets_, features(critic_net_, targets_, true, ha_1_, feat_1_), a_.data(), n, hs_1_, q1_.data());
      },
      [&] {
        CriticForward(q2_target, features(critic_net_, q2_target, true, ha_2_, feat_2_), a_.data(), n, hs_2_,
                      q2_.data());
      });
  const float gamma = static_cast<float>(config_.gamma);
  for (int r = 0; r < n; ++r) {
    y_[r] = b.reward[r] + gamma * (1.0f - b.terminated[r]) * (std::min(q1_[r], q2_[r]) - alpha * logp_[r]);
  }

  // 2. Critic loss and its gradient; Adam step on both critics.
  const float *f1 = nullptr, *f2 = nullptr;
  Both(
      [&] {
        f1 = features(critic_net_, critics_, false, ha_1_, feat_1_);
        CriticForward(critics_, f1, b.action.data(), n, hs_1_, q1_.data());
      },
      [&] {
        f2 = features(critic_net_, q2, false, ha_2_, feat_2_);
        CriticForward(q2, f2, b.action.data(), n, hs_2_, q2_.data());
      });
  double l1 = 0, l2 = 0, qsum = 0;
  const float inv_n = 1.0f / static_cast<float>(n);
  for (int r = 0; r < n; ++r) {
    const float e1 = q1_[r] - y_[r], e2 = q2_[r] - y_[r];
    l1 += e1 * e1;
    l2 += e2 * e2;
    qsum += q1_[r];
    dq1_[r] = 2.0f * e1 * inv_n;
    dq2_[r] = 2.0f * e2 * inv_n;
  }
  st.critic_loss = (l1 + l2) / n;
  st.q_mean = qsum / n;
  Both(
      [&] {
        CriticBackward(critics_, critic_grad_.data(), f1, b.action.data(), n, hs_1_, dq1_.data(), nullptr,
                       conv ? dfeat_1_.data() : nullptr, dh_, dh2_);
        if (conv) ConvBackward(critic_net_, critics_, critic_grad_.data(), dfeat_1_.data(), n, ha_1_);
      },
      [&] {
        CriticBackward(q2, q2_grad, f2, b.action.data(), n, hs_2_, dq2_.data(), nullptr,
                       conv ? dfeat_2_.data() : nullptr, dh_b_, dh2_b_);
        if (conv) ConvBackward(critic_net_, q2, q2_grad, dfeat_2_.data(), n, ha_2_);
      });
  critic_opt.Step(critics_, critic_grad_.data());

  // 3. Actor loss through the updated critics (dQ/da only); Adam step on the actor.
  const float* fa = features(actor_net_, actor_, false, ha_a_, feat_a_);
  actor_sample(fa, eps_pi);
  Both(
      [&] {
        f1 = features(critic_net_, critics_, false, ha_1_, feat_1_);
        CriticForward(critics_, f1, a_.data(), n, hs_1_, q1_.data());
      },
      [&] {
        f2 = features(critic_net_, q2, false, ha_2_, feat_2_);
        CriticForward(q2, f2, a_.data(), n, hs_2_, q2_.data());
      });
  double la = 0, lpsum = 0;
  for (int r = 0; r < n; ++r) {
    const float q = std::min(q1_[r], q2_[r]);
    la += alpha * logp_[r] - q;
    lpsum += logp_[r];
    // min's gradient goes to the smaller one (half to each on a tie, as torch's minimum).
    const float w1 = q1_[r] < q2_[r] ? 1.0f : (q1_[r] == q2_[r] ? 0.5f : 0.0f);
    dq1_[r] = -w1 * inv_n;
    dq2_[r] = -(1.0f - w1) * inv_n;
  }
  st.actor_loss = la / n;
  st.entropy = -lpsum / n;
  Both([&] { CriticBackward(critics_, nullptr, f1, a_.data(), n, hs_1_, dq1_.data(), da_.data(), nullptr, dh_, dh2_); },
       [&] { CriticBackward(q2, nullptr, f2, a_.data(), n, hs_2_, dq2_.data(), da2_.data(), nullptr, dh_b_, dh2_b_); });
  const float dlogp = alpha * inv_n;
  for (size_t i = 0; i < n2; ++i) {
    const float a = a_[i], u = u_[i];
    const float dlogp_du = 2.0f - 4.0f / (1.0f + std::exp(2.0f * u));  // d/du of -log(1 - tanh(u)^2)
    const float gu = (da_[i] + da2_[i]) * (1.0f - a * a) + dlogp * dlogp_du;
    const float t = std::tanh(raw_[i]);
    const float ls = lo + half_range * (t + 1.0f);
    gmean_[i] = gu;
    graw_[i] = (gu * std::exp(ls) * eps_pi[i] - dlogp) * half_range * (1.0f - t * t);
  }
  {
    const float* hl = hs_a_.h.back().data();
    float* g = actor_grad_.data();
    const size_t nh = static_cast<size_t>(n) * h;
    dh_.resize(nh);
    dh2_.resize(nh);
    Gemm(true, false, kActDim, h, n, 1.0f, gmean_.data(), kActDim, hl, h, 0.0f, g + mean_head.w, h);
    ColSum(gmean_.data(), n, kActDim, g + mean_head.b);
    Gemm(true, false, kActDim, h, n, 1.0f, graw_.data(), kActDim, hl, h, 0.0f, g + std_head.w, h);
    ColSum(graw_.data(), n, kActDim, g + std_head.b);
    Gemm(false, false, n, h, kActDim, 1.0f, gmean_.data(), kActDim, actor_ + mean_head.w, h, 0.0f, dh_.data(), h);
    Gemm(false, false, n, h, kActDim, 1.0f, graw_.data(), kActDim, actor_ + std_head.w, h, 1.0f, dh_.data(), h);
    ReluMask(dh_.data(), hl, nh);
    for (size_t l = actor_net_.trunk.size(); l-- > 0;) {
      const Dense& d = actor_net_.trunk[l];
      const float* x = l > 0 ? hs_a_.h[l - 1].data() : fa;
      Gemm(true, false, h, d.in, n, 1.0f, dh_.data(), h, x, l > 0 ? h : feat_dim_, 0.0f, g + d.w, d.in);
      ColSum(dh_.data(), n, h, g + d.b);
      if (l > 0) {
        Gemm(false, false, n, h, h, 1.0f, dh_.data(), h, actor_ + d.w, h, 0.0f, dh2_.data(), h);
        ReluMask(dh2_.data(), x, nh);
        dh_.swap(dh2_);
      } else if (conv) {
        // On into the actor's conv head (dfeat_a_'s columns past feat_actor_ are never read).
        Gemm(false, false, n, feat_actor_, h, 1.0f, dh_.data(), h, actor_ + d.w, d.in, 0.0f, dfeat_a_.data(),
             feat_dim_);
        ConvBackward(actor_net_, actor_, g, dfeat_a_.data(), n, ha_a_);
      }
    }
  }
  actor_opt.Step(actor_, actor_grad_.data());

  // 4. Temperature: L = -mean(log_alpha (logp + target_entropy)).
  double ent_sum = 0;
  for (int r = 0; r < n; ++r) ent_sum += logp_[r] + config_.target_entropy;
  st.alpha_loss = -static_cast<double>(*log_alpha_) * ent_sum / n;
  alpha_grad_[0] = static_cast<float>(-ent_sum / n);
  alpha_opt.Step(log_alpha_, alpha_grad_.data());
  st.alpha = std::exp(static_cast<double>(*log_alpha_));

  // 5. Polyak averaging of both target critics: one pass over the flat buffers.
  PolyakLoop(2 * critic_size_, targets_, critics_, static_cast<float>(1.0 - config_.tau), static_cast<float>(config_.tau));
  return st;
}

}  // namespace socnav::rl::fused
