#include "core/rl/sac.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <torch/script.h>
#include <torch/torch.h>

#include "core/rl/sac_fused.h"

namespace socnav::rl {
namespace {

namespace nn = torch::nn;

// The lidar featurising head, over the actor's part of a row (its first in_dim = obs_dim - critic_state floats).
// "mlp": identity (the trunk reads that whole part), with lidar_near > 0 followed by exp(-x / near_scale) of
// every lidar value x (near_scale = lidar_near / lidar_range, in observation units). "conv": two 1D convolutions
// (kernel 5 stride 2, kernel 3 stride 2, ReLU) and a linear layer with ReLU over the lidar, whose input
// channels are the current ranges x_0 and the previous frames' x_1 .. x_H (NetSpec::lidar_history), then, with
// lidar_near > 0, exp(-x_j / near_scale) of each; output [observation without the lidar and its history, lidar
// features]. A critic's features end with the row's critic state.
struct FeaturesImpl : nn::Module {
  FeaturesImpl(const SacConfig& c, const NetSpec& s, bool critic)
      : spec(s),
        conv(c.lidar_head == "conv"),
        near_scale(c.lidar_near / s.lidar_range),
        in_dim(s.actor_dim()),
        extra(critic ? s.critic_state : 0) {
    if (!conv) {
      out_dim = in_dim + (near_scale > 0.0 ? s.lidar_beams : 0) + extra;
      return;
    }
    const int in_channels = (1 + s.lidar_history) * (near_scale > 0.0 ? 2 : 1);
    conv1 = register_module("conv1", nn::Conv1d(nn::Conv1dOptions(in_channels, c.conv_channels, 5).stride(2)));
    conv2 = register_module("conv2", nn::Conv1d(nn::Conv1dOptions(c.conv_channels, c.conv_channels, 3).stride(2)));
    const int l1 = (s.lidar_beams - 5) / 2 + 1;
    const int l2 = (l1 - 3) / 2 + 1;
    flat = c.conv_channels * l2;
    linear = register_module("linear", nn::Linear(flat, c.conv_features));
    out_dim = in_dim - (1 + s.lidar_history) * s.lidar_beams + c.conv_features + extra;
  }
  torch::Tensor forward(const torch::Tensor& rows) {
    const bool whole = rows.size(1) == in_dim;  // no critic state in the rows (always so without one)
    torch::Tensor obs = whole ? rows : rows.narrow(1, 0, in_dim);
    torch::Tensor f;
    if (!conv) {
      f = near_scale <= 0.0
              ? obs
              : torch::cat({obs, torch::exp(obs.narrow(1, spec.lidar_offset, spec.lidar_beams) * (-1.0 / near_scale))}, 1);
    } else {
      const int64_t beams = spec.lidar_beams, frames = spec.lidar_history;
      const int64_t history = in_dim - frames * beams;  // where the previous frames start
      const int64_t rest = history - spec.lidar_offset - beams;
      torch::Tensor lidar = obs.narrow(1, spec.lidar_offset, beams).unsqueeze(1);
      if (frames > 0) lidar = torch::cat({lidar, obs.narrow(1, history, frames * beams).view({-1, frames, beams})}, 1);
      if (near_scale > 0.0) lidar = torch::cat({lidar, torch::exp(lidar * (-1.0 / near_scale))}, 1);
      torch::Tensor h = torch::relu(conv2(torch::relu(conv1(lidar))));
      h = torch::relu(linear(h.flatten(1)));
      f = torch::cat({obs.narrow(1, 0, spec.lidar_offset), obs.narrow(1, spec.lidar_offset + spec.lidar_beams, rest), h},
                     1);
    }
    return extra > 0 ? torch::cat({f, rows.narrow(1, in_dim, extra)}, 1) : f;
  }
  NetSpec spec;
  bool conv;
  double near_scale = 0.0;  // observation units; 0: no near-field features
  int in_dim = 0;           // the actor's part of a row
  int extra = 0;            // critic state floats appended (critics only)
  int out_dim = 0, flat = 0;
  nn::Conv1d conv1{nullptr}, conv2{nullptr};
  nn::Linear linear{nullptr};
};
TORCH_MODULE(Features);

// Linear -> [LayerNorm without scale or shift, when `norm`] -> ReLU, hidden_layers times, `width` wide. The
// norm has no parameters, so the parameters (and the weights a seed draws) are those of the plain trunk.
nn::Sequential Trunk(int in, int width, const SacConfig& c, bool norm) {
  nn::Sequential seq;
  for (int l = 0; l < c.hidden_layers; ++l) {
    seq->push_back(nn::Linear(l == 0 ? in : width, width));
    if (norm) seq->push_back(nn::LayerNorm(nn::LayerNormOptions({width}).elementwise_affine(false).eps(1e-5)));
    seq->push_back(nn::ReLU());
  }
  return seq;
}

struct ActorImpl : nn::Module {
  ActorImpl(const SacConfig& c, const NetSpec& s) {
    features = register_module("features", Features(c, s, false));
    trunk = register_module("trunk", Trunk(features->out_dim, c.hidden, c, false));
    mean = register_module("mean", nn::Linear(c.hidden, kActDim));
    log_std = register_module("log_std", nn::Linear(c.hidden, kActDim));
    log_std_min = c.log_std_min;
    log_std_max = c.log_std_max;
  }
  // Mean and log std of the pre-squash Gaussian.
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& obs) {
    torch::Tensor h = trunk->forward(features(obs));
    torch::Tensor ls = torch::tanh(log_std(h));
    ls = log_std_min + 0.5 * (log_std_max - log_std_min) * (ls + 1.0);
    return {mean(h), ls};
  }
  Features features{nullptr};
  nn::Sequential trunk{nullptr};
  nn::Linear mean{nullptr}, log_std{nullptr};
  double log_std_min = -5, log_std_max = 1;
};
TORCH_MODULE(Actor);

struct CriticImpl : nn::Module {
  CriticImpl(const SacConfig& c, const NetSpec& s) {
    features = register_module("features", Features(c, s, true));
    trunk = register_module("trunk", Trunk(features->out_dim + kActDim, c.CriticWidth(), c, c.critic_norm == "layer"));
    out = register_module("out", nn::Linear(c.CriticWidth(), 1));
  }
  torch::Tensor forward(const torch::Tensor& obs, const torch::Tensor& act) {
    return out(trunk->forward(torch::cat({features(obs), act}, 1))).squeeze(1);
  }
  Features features{nullptr};
  nn::Sequential trunk{nullptr};
  nn::Linear out{nullptr};
};
TORCH_MODULE(Critic);

torch::Tensor FromRows(const std::vector<float>& v, int64_t rows, int64_t cols) {
  return torch::from_blob(const_cast<float*>(v.data()), {rows, cols}, torch::kFloat32);
}
torch::Tensor FromVec(const std::vector<float>& v) {
  return torch::from_blob(const_cast<float*>(v.data()), {static_cast<int64_t>(v.size())}, torch::kFloat32);
}

std::vector<float> Normals(Rng& rng, size_t n) {
  std::vector<float> v(n);
  for (auto& x : v) x = static_cast<float>(rng.Normal());
  return v;
}

// a = tanh(mean + std eps) and log pi(a) summed over the action dimensions.
std::pair<torch::Tensor, torch::Tensor> SquashedSample(const torch::Tensor& mean, const torch::Tensor& log_std,
                                                       const torch::Tensor& eps) {
  torch::Tensor u = mean + log_std.exp() * eps;
  torch::Tensor a = torch::tanh(u);
  torch::Tensor normal_logp = -0.5 * eps.pow(2) - log_std - 0.5 * std::log(2.0 * M_PI);
  torch::Tensor log_det = 2.0 * (std::log(2.0) - u - torch::nn::functional::softplus(-2.0 * u));
  return {a, (normal_logp - log_det).sum(1)};
}

void CopyParams(nn::Module& from, nn::Module& to) {
  torch::NoGradGuard guard;
  auto src = from.parameters(), dst = to.parameters();
  for (size_t i = 0; i < src.size(); ++i) dst[i].copy_(src[i]);
}

std::vector<float> ToVector(const torch::Tensor& t) {
  torch::Tensor c = t.detach().contiguous().to(torch::kFloat32);
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

nlohmann::json DenseJson(const nn::Linear& l) {
  return {{"in", l->options.in_features()},
          {"out", l->options.out_features()},
          {"weight", ToVector(l->weight)},
          {"bias", ToVector(l->bias)}};
}

// Makes the parameters of `modules` (in order) views into one new flat float tensor, keeping their values, and
// returns it. Called again after anything that replaces a parameter's storage (Module::load does).
torch::Tensor Flatten(const std::vector<nn::Module*>& modules, torch::Tensor flat = {}) {
  torch::NoGradGuard guard;
  int64_t total = 0;
  for (nn::Module* mod : modules)
    for (const auto& p : mod->parameters()) total += p.numel();
  if (!flat.defined()) flat = torch::empty({total}, torch::kFloat32);
  assert(flat.numel() == total);
  int64_t off = 0;
  for (nn::Module* mod : modules) {
    for (auto& p : mod->parameters()) {
      torch::Tensor view = flat.narrow(0, off, p.numel()).view(p.sizes());
      if (view.data_ptr() != p.data_ptr()) view.copy_(p);
      p.set_data(view);
      off += p.numel();
    }
  }
  return flat;
}

// The fused engine's Adam moments <-> torch's Adam state (the checkpoint format of both engines): one
// AdamParamState per parameter, as torch's Adam creates them at its first step.
void ExportAdam(const fused::Adam& a, const std::vector<torch::Tensor>& params, torch::optim::Adam& opt) {
  opt.state().clear();
  if (a.step == 0) return;
  int64_t off = 0;
  for (const auto& p : params) {
    auto st = std::make_unique<torch::optim::AdamParamState>();
    st->step(a.step);
    st->exp_avg(torch::from_blob(const_cast<float*>(a.m.data() + off), p.sizes(), torch::kFloat32).clone());
    st->exp_avg_sq(torch::from_blob(const_cast<float*>(a.v.data() + off), p.sizes(), torch::kFloat32).clone());
    st->max_exp_avg_sq(torch::zeros_like(p));
    opt.state()[c10::guts::to_string(p.unsafeGetTensorImpl())] = std::move(st);
    off += p.numel();
  }
}

void ImportAdam(const torch::optim::Adam& opt, const std::vector<torch::Tensor>& params, fused::Adam& a) {
  std::fill(a.m.begin(), a.m.end(), 0.0f);
  std::fill(a.v.begin(), a.v.end(), 0.0f);
  a.step = 0;
  int64_t off = 0;
  for (const auto& p : params) {
    auto it = opt.state().find(c10::guts::to_string(p.unsafeGetTensorImpl()));
    if (it != opt.state().end()) {
      const auto& st = static_cast<const torch::optim::AdamParamState&>(*it->second);
      a.step = std::max<long>(a.step, st.step());
      torch::Tensor m = st.exp_avg().contiguous(), v = st.exp_avg_sq().contiguous();
      std::copy(m.data_ptr<float>(), m.data_ptr<float>() + p.numel(), a.m.begin() + off);
      std::copy(v.data_ptr<float>(), v.data_ptr<float>() + p.numel(), a.v.begin() + off);
    }
    off += p.numel();
  }
}

}  // namespace

struct SacAgent::Impl {
  Impl(const SacConfig& c, const NetSpec& s)
      : config(c),
        spec(s),
        actor(c, s),
        q1(c, s),
        q2(c, s),
        q1_target(c, s),
        q2_target(c, s),
        log_alpha(torch::full({1}, std::log(c.init_alpha), torch::requires_grad())),
        actor_opt(actor->parameters(), torch::optim::AdamOptions(c.actor_lr)),
        critic_opt(CriticParams(), torch::optim::AdamOptions(c.critic_lr)),
        alpha_opt(std::vector<torch::Tensor>{log_alpha}, torch::optim::AdamOptions(c.alpha_lr)) {
    CopyParams(*q1, *q1_target);
    CopyParams(*q2, *q2_target);
    for (auto& p : q1_target->parameters()) p.set_requires_grad(false);
    for (auto& p : q2_target->parameters()) p.set_requires_grad(false);
    if (c.engine == "fused") {
      engine = std::make_unique<fused::FusedSac>(c, s);
      Rebind();
    }
  }

  // Fused engine: the modules' parameters become views of three flat buffers the engine updates in place.
  void Rebind() {
    actor_flat = Flatten({actor.ptr().get()}, actor_flat);
    critics_flat = Flatten({q1.ptr().get(), q2.ptr().get()}, critics_flat);
    targets_flat = Flatten({q1_target.ptr().get(), q2_target.ptr().get()}, targets_flat);
    assert(static_cast<size_t>(actor_flat.numel()) == engine->actor_size());
    assert(static_cast<size_t>(critics_flat.numel()) == 2 * engine->critic_size());
    engine->Bind(actor_flat.data_ptr<float>(), critics_flat.data_ptr<float>(), targets_flat.data_ptr<float>(),
                 log_alpha.data_ptr<float>());
  }
  void ExportOptimizers() {
    ExportAdam(engine->actor_opt, actor->parameters(), actor_opt);
    ExportAdam(engine->critic_opt, CriticParams(), critic_opt);
    ExportAdam(engine->alpha_opt, {log_alpha}, alpha_opt);
  }
  void ImportOptimizers() {
    ImportAdam(actor_opt, actor->parameters(), engine->actor_opt);
    ImportAdam(critic_opt, CriticParams(), engine->critic_opt);
    ImportAdam(alpha_opt, {log_alpha}, engine->alpha_opt);
  }

  std::vector<torch::Tensor> CriticParams() {
    std::vector<torch::Tensor> p = q1->parameters();
    for (auto& t : q2->parameters()) p.push_back(t);
    return p;
  }

  void SetCriticGrad(bool on) {
    for (auto& p : q1->parameters()) p.set_requires_grad(on);
    for (auto& p : q2->parameters()) p.set_requires_grad(on);
  }

  nn::Module& Network(const std::string& name) {
    if (name == "actor") return *actor;
    if (name == "q1") return *q1;
    if (name == "q2") return *q2;
    if (name == "q1_target") return *q1_target;
    if (name == "q2_target") return *q2_target;
    assert(false && "unknown network");
    return *actor;
  }

  torch::Tensor CriticLoss(const torch::Tensor& obs, const torch::Tensor& act, const torch::Tensor& rew,
                           const torch::Tensor& next_obs, const torch::Tensor& term, const torch::Tensor& eps_next,
                           torch::Tensor* q1_out) {
    torch::Tensor y;
    {
      torch::NoGradGuard guard;
      auto [mean, log_std] = actor->forward(next_obs);
      auto [next_a, next_logp] = SquashedSample(mean, log_std, eps_next);
      torch::Tensor q_next = torch::min(q1_target->forward(next_obs, next_a), q2_target->forward(next_obs, next_a));
      y = rew + config.gamma * (1.0 - term) * (q_next - log_alpha.exp() * next_logp);
    }
    torch::Tensor q1v = q1->forward(obs, act), q2v = q2->forward(obs, act);
    if (q1_out) *q1_out = q1v.detach();
    return (q1v - y).pow(2).mean() + (q2v - y).pow(2).mean();
  }

  // Actor loss and the log-probabilities of its actions (for the alpha loss).
  std::pair<torch::Tensor, torch::Tensor> ActorLoss(const torch::Tensor& obs, const torch::Tensor& eps_pi) {
    auto [mean, log_std] = actor->forward(obs);
    auto [a, logp] = SquashedSample(mean, log_std, eps_pi);
    torch::Tensor q = torch::min(q1->forward(obs, a), q2->forward(obs, a));
    return {(log_alpha.exp().detach() * logp - q).mean(), logp};
  }

  torch::Tensor AlphaLoss(const torch::Tensor& logp) {
    return -(log_alpha * (logp.detach() + config.target_entropy)).mean();
  }

  SacConfig config;
  NetSpec spec;
  Actor actor;
  Critic q1, q2, q1_target, q2_target;
  torch::Tensor log_alpha;
  torch::optim::Adam actor_opt, critic_opt, alpha_opt;
  long updates = 0;
  std::unique_ptr<fused::FusedSac> engine;  // null: the torch engine
  torch::Tensor actor_flat, critics_flat, targets_flat;
};

SacAgent::SacAgent(const SacConfig& config, const NetSpec& spec, uint64_t init_seed) {
  torch::manual_seed(init_seed);
  impl_ = std::make_unique<Impl>(config, spec);
}

SacAgent::~SacAgent() = default;

const NetSpec& SacAgent::spec() const { return impl_->spec; }

void SacAgent::ActStochastic(const float* obs, int n, Rng& rng, float* actions) {
  torch::NoGradGuard guard;
  torch::Tensor o = torch::from_blob(const_cast<float*>(obs), {n, impl_->spec.obs_dim}, torch::kFloat32);
  auto [mean, log_std] = impl_->actor->forward(o);
  std::vector<float> eps = Normals(rng, static_cast<size_t>(n) * kActDim);
  torch::Tensor a = torch::tanh(mean + log_std.exp() * FromRows(eps, n, kActDim)).contiguous();
  std::copy(a.data_ptr<float>(), a.data_ptr<float>() + n * kActDim, actions);
}

void SacAgent::ActDeterministic(const float* obs, int n, float* actions) {
  torch::NoGradGuard guard;
  torch::Tensor o = torch::from_blob(const_cast<float*>(obs), {n, impl_->spec.obs_dim}, torch::kFloat32);
  torch::Tensor a = torch::tanh(impl_->actor->forward(o).first).contiguous();
  std::copy(a.data_ptr<float>(), a.data_ptr<float>() + n * kActDim, actions);
}

std::array<double, kActDim> SacAgent::ToEnvAction(const float* a) const {
  std::array<double, kActDim> out;
  for (int i = 0; i < kActDim; ++i) {
    const double lo = impl_->spec.action_low[i], hi = impl_->spec.action_high[i];
    out[i] = lo + 0.5 * (static_cast<double>(a[i]) + 1.0) * (hi - lo);
  }
  return out;
}

UpdateStats SacAgent::Update(const Batch& b, Rng& rng) {
  Impl& m = *impl_;
  const int n = b.size, d = m.spec.obs_dim;
  torch::Tensor obs = FromRows(b.obs, n, d), next_obs = FromRows(b.next_obs, n, d);
  torch::Tensor act = FromRows(b.action, n, kActDim), rew = FromVec(b.reward), term = FromVec(b.terminated);
  std::vector<float> eps_next = Normals(rng, static_cast<size_t>(n) * kActDim);
  std::vector<float> eps_pi = Normals(rng, static_cast<size_t>(n) * kActDim);
  if (m.engine) {
    UpdateStats fst = m.engine->Update(b, eps_next.data(), eps_pi.data());
    ++m.updates;
    return fst;
  }
  UpdateStats st;

  torch::Tensor q1v;
  torch::Tensor critic_loss = m.CriticLoss(obs, act, rew, next_obs, term, FromRows(eps_next, n, kActDim), &q1v);
  m.critic_opt.zero_grad();
  critic_loss.backward();
  m.critic_opt.step();

  m.SetCriticGrad(false);  // the actor loss needs dQ/da, not dQ/dtheta
  auto [actor_loss, logp] = m.ActorLoss(obs, FromRows(eps_pi, n, kActDim));
  m.actor_opt.zero_grad();
  actor_loss.backward();
  m.actor_opt.step();
  m.SetCriticGrad(true);

  torch::Tensor alpha_loss = m.AlphaLoss(logp);
  m.alpha_opt.zero_grad();
  alpha_loss.backward();
  m.alpha_opt.step();

  {
    torch::NoGradGuard guard;
    const double tau = m.config.tau;
    for (auto [src, dst] : {std::pair{&m.q1, &m.q1_target}, std::pair{&m.q2, &m.q2_target}}) {
      auto s = (*src)->parameters(), t = (*dst)->parameters();
      for (size_t i = 0; i < s.size(); ++i) t[i].mul_(1.0 - tau).add_(s[i], tau);
    }
  }
  ++m.updates;
  st.critic_loss = critic_loss.item<double>();
  st.actor_loss = actor_loss.item<double>();
  st.alpha_loss = alpha_loss.item<double>();
  st.alpha = m.log_alpha.exp().item<double>();
  st.q_mean = q1v.mean().item<double>();
  st.entropy = -logp.mean().item<double>();
  return st;
}

int SacAgent::SetLanes(int lanes) {
  if (!impl_->engine) return 1;
  impl_->engine->set_lanes(lanes >= 2 ? 2 : 1);
  return impl_->engine->lanes();
}

long SacAgent::updates() const { return impl_->updates; }
double SacAgent::alpha() const { return impl_->log_alpha.exp().item<double>(); }

Losses SacAgent::ComputeLosses(const Batch& b, const std::vector<float>& eps_next, const std::vector<float>& eps_pi) {
  Impl& m = *impl_;
  const int n = b.size, d = m.spec.obs_dim;
  torch::Tensor obs = FromRows(b.obs, n, d), next_obs = FromRows(b.next_obs, n, d);
  torch::Tensor act = FromRows(b.action, n, kActDim), rew = FromVec(b.reward), term = FromVec(b.terminated);
  Losses l;
  l.critic = m.CriticLoss(obs, act, rew, next_obs, term, FromRows(eps_next, n, kActDim), nullptr).item<double>();
  auto [actor_loss, logp] = m.ActorLoss(obs, FromRows(eps_pi, n, kActDim));
  l.actor = actor_loss.item<double>();
  l.alpha = m.AlphaLoss(logp).item<double>();
  return l;
}

std::vector<std::vector<float>> SacAgent::Parameters(const std::string& network) const {
  std::vector<std::vector<float>> out;
  if (network == "log_alpha") {
    out.push_back(ToVector(impl_->log_alpha));
    return out;
  }
  for (const auto& p : impl_->Network(network).parameters()) out.push_back(ToVector(p));
  return out;
}

void SacAgent::SetParameters(const std::string& network, const std::vector<std::vector<float>>& values) {
  torch::NoGradGuard guard;
  if (network == "log_alpha") {
    impl_->log_alpha.fill_(values.at(0).at(0));
    return;
  }
  auto params = impl_->Network(network).parameters();
  assert(params.size() == values.size());
  for (size_t i = 0; i < params.size(); ++i) {
    assert(static_cast<size_t>(params[i].numel()) == values[i].size());
    params[i].copy_(torch::from_blob(const_cast<float*>(values[i].data()), params[i].sizes(), torch::kFloat32));
  }
}

Status SacAgent::Save(std::ostream& os) const {
  try {
    torch::serialize::OutputArchive archive;
    if (impl_->engine) impl_->ExportOptimizers();
    const Impl& m = *impl_;
    for (auto [name, module] : {std::pair<const char*, nn::Module*>{"actor", m.actor.ptr().get()},
                                {"q1", m.q1.ptr().get()},
                                {"q2", m.q2.ptr().get()},
                                {"q1_target", m.q1_target.ptr().get()},
                                {"q2_target", m.q2_target.ptr().get()}}) {
      torch::serialize::OutputArchive sub;
      module->save(sub);
      archive.write(name, sub);
    }
    for (auto [name, opt] : {std::pair<const char*, const torch::optim::Optimizer*>{"actor_opt", &m.actor_opt},
                             {"critic_opt", &m.critic_opt},
                             {"alpha_opt", &m.alpha_opt}}) {
      torch::serialize::OutputArchive sub;
      const_cast<torch::optim::Optimizer*>(opt)->save(sub);
      archive.write(name, sub);
    }
    archive.write("log_alpha", m.log_alpha.detach());
    archive.write("updates", torch::tensor(static_cast<int64_t>(m.updates)));
    std::ostringstream bytes;
    archive.save_to(bytes);
    const std::string s = bytes.str();
    const uint64_t size = s.size();
    os.write(reinterpret_cast<const char*>(&size), sizeof(size));
    os.write(s.data(), static_cast<std::streamsize>(s.size()));
  } catch (const std::exception& e) {
    return Status::Error(std::string("saving the learner: ") + e.what());
  }
  return os ? Status::Ok() : Status::Error("saving the learner: write failed");
}

Status SacAgent::Load(std::istream& is) {
  uint64_t size = 0;
  if (!is.read(reinterpret_cast<char*>(&size), sizeof(size)) || size > (uint64_t{1} << 34)) {
    return Status::Error("loading the learner: truncated");
  }
  std::string s(size, '\0');
  if (!is.read(s.data(), static_cast<std::streamsize>(size))) return Status::Error("loading the learner: truncated");
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(s.data(), s.size());
    Impl& m = *impl_;
    for (auto [name, module] : {std::pair<const char*, nn::Module*>{"actor", m.actor.ptr().get()},
                                {"q1", m.q1.ptr().get()},
                                {"q2", m.q2.ptr().get()},
                                {"q1_target", m.q1_target.ptr().get()},
                                {"q2_target", m.q2_target.ptr().get()}}) {
      torch::serialize::InputArchive sub;
      archive.read(name, sub);
      module->load(sub);
    }
    for (auto [name, opt] : {std::pair<const char*, torch::optim::Optimizer*>{"actor_opt", &m.actor_opt},
                             {"critic_opt", &m.critic_opt},
                             {"alpha_opt", &m.alpha_opt}}) {
      torch::serialize::InputArchive sub;
      archive.read(name, sub);
      opt->load(sub);
    }
    torch::Tensor la, upd;
    archive.read("log_alpha", la);
    archive.read("updates", upd);
    {
      torch::NoGradGuard guard;
      m.log_alpha.copy_(la);
    }
    m.updates = upd.item<int64_t>();
    for (auto& p : m.q1_target->parameters()) p.set_requires_grad(false);
    for (auto& p : m.q2_target->parameters()) p.set_requires_grad(false);
    if (m.engine) {
      m.Rebind();
      m.ImportOptimizers();
    }
  } catch (const std::exception& e) {
    return Status::Error(std::string("loading the learner (different network config?): ") + e.what());
  }
  return Status::Ok();
}

nlohmann::json SacAgent::ExportPolicyJson(const nlohmann::json& info) const {
  const Impl& m = *impl_;
  nlohmann::json doc = {{"format", "socnav-policy/1"},
                        {"obs_dim", m.spec.actor_dim()},
                        {"lidar_offset", m.spec.lidar_offset},
                        {"lidar_beams", m.spec.lidar_beams},
                        {"lidar_history", m.spec.lidar_history},
                        {"action_low", m.spec.action_low},
                        {"action_high", m.spec.action_high}};
  const Features& f = m.actor->features;
  if (f->conv) {
    nlohmann::json convs = nlohmann::json::array();
    for (const nn::Conv1d& c : {f->conv1, f->conv2}) {
      convs.push_back({{"in", c->options.in_channels()},
                       {"out", c->options.out_channels()},
                       {"kernel", c->options.kernel_size()->at(0)},
                       {"stride", c->options.stride()->at(0)},
                       {"weight", ToVector(c->weight)},
                       {"bias", ToVector(c->bias)}});
    }
    doc["lidar_head"] = {{"type", "conv"}, {"convs", convs}, {"linear", DenseJson(f->linear)}};
  } else {
    doc["lidar_head"] = {{"type", "mlp"}};
  }
  if (f->near_scale > 0.0) doc["lidar_head"]["near_scale"] = f->near_scale;
  nlohmann::json trunk = nlohmann::json::array();
  for (const auto& child : m.actor->trunk->children()) {
    if (auto* lin = child->as<nn::LinearImpl>()) {
      trunk.push_back({{"in", lin->options.in_features()},
                       {"out", lin->options.out_features()},
                       {"weight", ToVector(lin->weight)},
                       {"bias", ToVector(lin->bias)}});
    }
  }
  doc["trunk"] = trunk;
  doc["mean"] = DenseJson(m.actor->mean);
  doc["info"] = info;
  return doc;
}

Status SacAgent::ExportTorchScript(const std::string& path) const {
  const Impl& m = *impl_;
  try {
    torch::jit::Module mod("SocnavActor");
    std::ostringstream src;
    src << "def forward(self, obs: Tensor) -> Tensor:\n";
    auto add = [&](const std::string& name, const torch::Tensor& t) { mod.register_parameter(name, t.detach().clone(), false); };
    const Features& f = m.actor->features;
    // The near features' factor -1 / near_scale, as the script writes it.
    char scale[64];
    std::snprintf(scale, sizeof(scale), "%.17g", f->near_scale > 0.0 ? -1.0 / f->near_scale : 0.0);
    if (f->conv) {
      add("conv1_weight", f->conv1->weight);
      add("conv1_bias", f->conv1->bias);
      add("conv2_weight", f->conv2->weight);
      add("conv2_bias", f->conv2->bias);
      add("lidar_weight", f->linear->weight);
      add("lidar_bias", f->linear->bias);
      const int off = m.spec.lidar_offset, beams = m.spec.lidar_beams, frames = m.spec.lidar_history;
      const int history = m.spec.actor_dim() - frames * beams, rest = history - off - beams;
      src << "    lidar = obs.narrow(1, " << off << ", " << beams << ").unsqueeze(1)\n";
      if (frames > 0) {
        src << "    lidar = torch.cat([lidar, obs.narrow(1, " << history << ", " << frames * beams << ").view(-1, "
            << frames << ", " << beams << ")], 1)\n";
      }
      if (f->near_scale > 0.0) src << "    lidar = torch.cat([lidar, torch.exp(lidar * " << scale << ")], 1)\n";
      src << "    h = torch.relu(torch.conv1d(lidar, self.conv1_weight, self.conv1_bias, [2]))\n"
          << "    h = torch.relu(torch.conv1d(h, self.conv2_weight, self.conv2_bias, [2]))\n"
          << "    h = torch.relu(torch.linear(h.flatten(1), self.lidar_weight, self.lidar_bias))\n"
          << "    x = torch.cat([obs.narrow(1, 0, " << off << "), obs.narrow(1, " << off + beams << ", " << rest
          << "), h], 1)\n";
    } else if (f->near_scale > 0.0) {
      src << "    x = torch.cat([obs, torch.exp(obs.narrow(1, " << m.spec.lidar_offset << ", " << m.spec.lidar_beams
          << ") * " << scale << ")], 1)\n";
    } else {
      src << "    x = obs\n";
    }
    int l = 0;
    for (const auto& child : m.actor->trunk->children()) {
      if (auto* lin = child->as<nn::LinearImpl>()) {
        add("trunk" + std::to_string(l) + "_weight", lin->weight);
        add("trunk" + std::to_string(l) + "_bias", lin->bias);
        src << "    x = torch.relu(torch.linear(x, self.trunk" << l << "_weight, self.trunk" << l << "_bias))\n";
        ++l;
      }
    }
    add("mean_weight", m.actor->mean->weight);
    add("mean_bias", m.actor->mean->bias);
    mod.register_buffer("low", torch::tensor({m.spec.action_low[0], m.spec.action_low[1]}, torch::kFloat32));
    mod.register_buffer("high", torch::tensor({m.spec.action_high[0], m.spec.action_high[1]}, torch::kFloat32));
    src << "    t = torch.tanh(torch.linear(x, self.mean_weight, self.mean_bias))\n"
        << "    return self.low + (t + 1.0) * 0.5 * (self.high - self.low)\n";
    mod.define(src.str());
    mod.save(path);
  } catch (const std::exception& e) {
    return Status::Error(std::string("TorchScript export: ") + e.what());
  }
  return Status::Ok();
}

Status SacAgent::SaveActorWeights(const std::string& path) const {
  try {
    torch::save(impl_->actor, path);
  } catch (const std::exception& e) {
    return Status::Error(std::string("saving actor weights: ") + e.what());
  }
  return Status::Ok();
}

Result<std::array<double, kActDim>> RunTorchScriptActor(const std::string& path, const std::vector<float>& obs) {
  try {
    torch::jit::Module mod = torch::jit::load(path);
    torch::NoGradGuard guard;
    torch::Tensor o = torch::from_blob(const_cast<float*>(obs.data()), {1, static_cast<int64_t>(obs.size())},
                                       torch::kFloat32);
    torch::Tensor a = mod.forward({o}).toTensor().contiguous();
    return std::array<double, kActDim>{a[0][0].item<double>(), a[0][1].item<double>()};
  } catch (const std::exception& e) {
    return Status::Error(path + ": " + e.what());
  }
}

void SetTorchThreads(int threads) { torch::set_num_threads(threads); }

}  // namespace socnav::rl
