#include "server/spec.h"

#include <cmath>
#include <cstdio>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <set>

#include "core/base/json_util.h"
#include "core/env/critic_state.h"
#include "core/layout/procedural.h"

namespace socnav::server {

bool LayoutCatalog::Has(const std::string& name) const {
  uint64_t seed = 0;
  return max_pedestrians.count(name) > 0 || layout::ParseProcName(name, &seed);
}

int LayoutCatalog::MaxPedestrians(const std::string& name) const {
  if (auto it = max_pedestrians.find(name); it != max_pedestrians.end()) return it->second;
  uint64_t seed = 0;
  return layout::ParseProcName(name, &seed) ? layout::kProcMaxPedestrians : 64;
}

namespace {

using json_util::TypeName;

std::string At(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string At(const std::string& path, size_t i) { return path + "[" + std::to_string(i) + "]"; }

// Accumulates field errors; every check reports and continues.
class Checker {
 public:
  std::vector<FieldError> errors;

  void Error(const std::string& field, const std::string& message) { errors.push_back({field, message}); }

  // Reports unknown keys (each one). Returns false when `v` is not an object.
  bool Keys(const Json& v, const std::string& path, std::initializer_list<const char*> allowed) {
    if (!v.is_object()) {
      Error(path.empty() ? "$" : path, std::string("expected an object, got ") + TypeName(v));
      return false;
    }
    for (auto it = v.begin(); it != v.end(); ++it) {
      bool known = false;
      for (const char* a : allowed) known = known || it.key() == a;
      if (!known) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
        Error(At(path, it.key()), "unknown key (allowed: " + list + ")");
      }
    }
    return true;
  }

  // An integer in [lo, hi]; nullopt (reported) when missing-and-required, of the wrong type or out of range.
  std::optional<long> Int(const Json& v, const std::string& field, long lo, long hi) {
    if (!v.is_number_integer()) {
      Error(field, std::string("expected an integer, got ") + TypeName(v));
      return std::nullopt;
    }
    const long x = v.get<long>();
    if (x < lo || x > hi) {
      Error(field, std::to_string(x) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
      return std::nullopt;
    }
    return x;
  }
  std::optional<long> IntKey(const Json& obj, const char* key, const std::string& path, long lo, long hi,
                             bool required) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(At(path, key), "required");
      return std::nullopt;
    }
    return Int(*it, At(path, key), lo, hi);
  }
  std::optional<std::string> StringKey(const Json& obj, const char* key, const std::string& path, size_t max_len,
                                       bool required) {
    auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) Error(At(path, key), "required");
      return std::nullopt;
    }
    if (!it->is_string()) {
      Error(At(path, key), std::string("expected a string, got ") + TypeName(*it));
      return std::nullopt;
    }
    const std::string s = it->get<std::string>();
    if (s.empty() || s.size() > max_len) {
      Error(At(path, key), "must be 1 to " + std::to_string(max_len) + " characters");
      return std::nullopt;
    }
    for (unsigned char c : s) {
      if (c < 0x20 || c == 0x7f) {
        Error(At(path, key), "must not contain control characters");
        return std::nullopt;
      }
    }
    return s;
  }
  void ObjectKey(const Json& obj, const char* key, const std::string& path) {
    auto it = obj.find(key);
    if (it != obj.end() && !it->is_object()) {
      Error(At(path, key), std::string("expected an object, got ") + TypeName(*it));
    }
  }
};

// Pedestrians of a training policy: a count or [min, max].
// max_peds bounds a count and a range's min; max_hi (default max_peds) a range's max.
void CheckPedestrianRange(Checker& c, const Json& v, const std::string& field, int max_peds, int max_hi = -1) {
  if (v.is_array()) {
    if (v.size() != 2) {
      c.Error(field, "expected a count or a [min, max] range");
      return;
    }
    auto lo = c.Int(v[0], At(field, size_t{0}), 0, max_peds);
    auto hi = c.Int(v[1], At(field, size_t{1}), 0, max_hi < 0 ? max_peds : max_hi);
    if (lo && hi && *lo > *hi) c.Error(field, "min must not exceed max");
    return;
  }
  c.Int(v, field, 0, max_peds);
}

// Pedestrian counts of an evaluation layout: a count, a list of counts, or a sweep {"from", "to", "step"}.
std::vector<int> ReadCounts(Checker& c, const Json& v, const std::string& field, int max_peds) {
  std::vector<int> out;
  if (v.is_number_integer()) {
    if (auto n = c.Int(v, field, 0, max_peds)) out.push_back(static_cast<int>(*n));
  } else if (v.is_array()) {
    if (v.empty()) c.Error(field, "expected at least one pedestrian count");
    if (v.size() > 64) c.Error(field, "at most 64 counts");
    for (size_t i = 0; i < v.size() && i < 64; ++i) {
      if (auto n = c.Int(v[i], At(field, i), 0, max_peds)) out.push_back(static_cast<int>(*n));
    }
  } else if (v.is_object()) {
    if (!c.Keys(v, field, {"from", "to", "step"})) return out;
    auto from = c.IntKey(v, "from", field, 0, max_peds, true);
    auto to = c.IntKey(v, "to", field, 0, max_peds, true);
    auto step = c.IntKey(v, "step", field, 1, 64, false);
    if (from && to) {
      if (*from > *to) {
        c.Error(At(field, "to"), "must not be less than from");
      } else {
        for (long n = *from; n <= *to; n += step.value_or(1)) out.push_back(static_cast<int>(n));
      }
    }
  } else {
    c.Error(field, std::string("expected a count, a list of counts or {\"from\", \"to\", \"step\"}, got ") +
                       TypeName(v));
  }
  std::sort(out.begin(), out.end());
  if (std::adjacent_find(out.begin(), out.end()) != out.end()) c.Error(field, "counts must be distinct");
  return out;
}

const std::set<std::string>& Baselines() {
  static const std::set<std::string> names = {"ros-nav", "orca"};
  return names;
}

// The train layouts of a policy (after a training set is expanded), validated.
std::vector<std::string> TrainLayouts(Checker& c, const Json& train, const std::string& path,
                                      const LayoutCatalog& layouts) {
  std::vector<std::string> out;
  std::string names;  // the catalog's training sets, for the errors
  for (const auto& [n, _] : layouts.training_sets) names += (names.empty() ? "" : ", ") + n;
  const bool has_set = train.contains("set"), has_layouts = train.contains("layouts");
  if (has_set == has_layouts) {
    c.Error(path, "give exactly one of \"set\" (" + names + ") or \"layouts\" (a list of layout names)");
    return out;
  }
  if (has_set) {
    const Json& s = train["set"];
    auto it = s.is_string() ? layouts.training_sets.find(s.get<std::string>()) : layouts.training_sets.end();
    if (it == layouts.training_sets.end()) {
      c.Error(At(path, "set"), "unknown training set (known: " + names + ")");
      return out;
    }
    for (const auto& l : it->second) {
      if (!layouts.Has(l)) c.Error(At(path, "set"), "training set needs layout " + l + ", which is not installed");
    }
    return it->second;
  }
  const Json& l = train["layouts"];
  const std::string field = At(path, "layouts");
  if (!l.is_array() || l.empty()) {
    c.Error(field, "expected a non-empty list of layout names");
    return out;
  }
  for (size_t i = 0; i < l.size(); ++i) {
    if (!l[i].is_string()) {
      c.Error(At(field, i), std::string("expected a layout name, got ") + TypeName(l[i]));
    } else if (!layouts.Has(l[i].get<std::string>())) {
      c.Error(At(field, i), "unknown layout \"" + l[i].get<std::string>() + "\" (GET /v1/layouts lists them)");
    } else if (std::find(out.begin(), out.end(), l[i].get<std::string>()) != out.end()) {
      c.Error(At(field, i), "layout listed twice");
    } else {
      out.push_back(l[i].get<std::string>());
    }
  }
  return out;
}

// The least (or, with `most`, the greatest) pedestrians.max of the layouts named.
int MaxPedestrians(const LayoutCatalog& layouts, const std::vector<std::string>& names, bool most = false) {
  if (most) {
    int m = 0;
    for (const auto& n : names) m = std::max(m, layouts.MaxPedestrians(n));
    return names.empty() ? 64 : m;
  }
  int m = 64;
  for (const auto& n : names) m = std::min(m, layouts.MaxPedestrians(n));
  return m;
}

void CheckTrain(Checker& c, const Json& train, const std::string& path, const LayoutCatalog& layouts,
                const SpecLimits& limits) {
  // Keys the daemon does not know (trainer options such as log_every) go into the job spec unchanged and are
  // checked by the worker's validator (ValidateJobs), which names them.
  if (!train.is_object()) {
    c.Error(path, std::string("expected an object, got ") + TypeName(train));
    return;
  }
  const auto names = TrainLayouts(c, train, path, layouts);
  if (!train.contains("pedestrians")) {
    c.Error(At(path, "pedestrians"), "required");
  } else {
    // pedestrians_fit "layout" (the worker's validator checks its value): each layout draws up to its own
    // maximum, so a range's max may reach the largest maximum; its min must fit every layout.
    const bool per_layout = train.value("pedestrians_fit", Json()).is_string() && train["pedestrians_fit"] == "layout";
    CheckPedestrianRange(c, train["pedestrians"], At(path, "pedestrians"), MaxPedestrians(layouts, names),
                         per_layout ? MaxPedestrians(layouts, names, true) : -1);
  }
  c.IntKey(train, "env_steps", path, 100, limits.max_env_steps, true);
  if (auto it = train.find("seeds"); it != train.end()) {
    const std::string field = At(path, "seeds");
    if (!it->is_array() || it->empty()) {
      c.Error(field, "expected a non-empty list of integer seeds");
    } else if (static_cast<int>(it->size()) > limits.max_seeds) {
      c.Error(field, "at most " + std::to_string(limits.max_seeds) + " seeds");
    } else {
      std::set<long> seen;
      for (size_t i = 0; i < it->size(); ++i) {
        auto s = c.Int((*it)[i], At(field, i), 0, INT32_MAX);
        if (s && !seen.insert(*s).second) c.Error(At(field, i), "seed listed twice");
      }
    }
  }
  c.IntKey(train, "num_envs", path, 1, 64, false);
  c.IntKey(train, "eval_every", path, 0, limits.max_env_steps, false);
  c.IntKey(train, "eval_episodes", path, 0, 10000, false);
  c.IntKey(train, "checkpoint_every", path, 0, limits.max_env_steps, false);
  c.ObjectKey(train, "sac", path);
  c.ObjectKey(train, "env", path);
  // A size over its limit is named at sac.buffer_size when the spec sets it (the buffer dominates both).
  auto over = [&](double bytes, double limit, const char* what, const char* limit_name) {
    if (limit <= 0 || bytes <= limit) return;
    char msg[320];
    std::snprintf(msg, sizeof msg, "%s would be about %.2f GiB, more than the %s of %.2f GiB", what,
                  bytes / 1073741824.0, limit_name, limit / 1073741824.0);
    const Json* sac = train.contains("sac") && train["sac"].is_object() ? &train["sac"] : nullptr;
    const bool buffer = sac && sac->contains("buffer_size");
    c.Error(buffer ? At(At(path, "sac"), "buffer_size") : At(path, "sac"), msg);
  };
  over(EstimateTrainMemory(train), limits.max_job_memory_bytes,
       "the memory the job needs (replay buffer and networks)", "limit per job");
  // The checkpoint holds the whole filled replay buffer: one over the daemon's upload limit would fail the
  // job at its first upload after the buffer outgrew it, possibly at the very end of the training.
  over(EstimateCheckpointBytes(train), limits.max_checkpoint_bytes,
       "the job's checkpoint (its filled replay buffer and networks)",
       "daemon's limit per artifact (socnavd --max-artifact)");
}

struct Cell {
  std::string layout;
  int pedestrians;
};

std::vector<Cell> CheckEvaluate(Checker& c, const Json& ev, const LayoutCatalog& layouts, const SpecLimits& limits) {
  std::vector<Cell> cells;
  const std::string path = "evaluate";
  if (!c.Keys(ev, path, {"layouts", "runs", "episodes", "record", "seed", "env"})) return cells;
  auto it = ev.find("layouts");
  if (it == ev.end()) {
    c.Error(At(path, "layouts"), "required");
  } else if (!it->is_object() || it->empty()) {
    c.Error(At(path, "layouts"), "expected an object {\"LAYOUT\": pedestrian counts, ...}");
  } else {
    for (auto l = it->begin(); l != it->end(); ++l) {
      const std::string field = At(At(path, "layouts"), l.key());
      // A procedural family ("PROC-TEST-200": the first 200 test layouts) is one cell per layout.
      if (const auto family = layout::ProcFamily(l.key()); !family.empty()) {
        const std::vector<int> counts = ReadCounts(c, l.value(), field, layout::kProcMaxPedestrians);
        for (const std::string& name : family) {
          for (int n : counts) cells.push_back({name, n});
        }
        continue;
      }
      if (!layouts.Has(l.key())) {
        c.Error(field, "unknown layout \"" + l.key() + "\" (GET /v1/layouts lists them)");
        continue;
      }
      for (int n : ReadCounts(c, l.value(), field, MaxPedestrians(layouts, {l.key()}))) cells.push_back({l.key(), n});
    }
  }
  c.IntKey(ev, "runs", path, 1, limits.max_runs, false);
  auto episodes = c.IntKey(ev, "episodes", path, 1, limits.max_episodes, false);
  if (auto record = c.IntKey(ev, "record", path, 0, 1000, false); record && *record > episodes.value_or(100)) {
    c.Error(At(path, "record"), "must not exceed episodes");
  }
  c.IntKey(ev, "seed", path, 0, INT32_MAX, false);
  c.ObjectKey(ev, "env", path);
  return cells;
}

std::vector<Cell> Cells(const Json& spec, const LayoutCatalog& layouts) {
  Checker unused;
  if (!spec.contains("evaluate")) return {};
  return CheckEvaluate(unused, spec["evaluate"], layouts, SpecLimits{});
}

}  // namespace

std::vector<FieldError> ValidateExperiment(const Json& spec, const LayoutCatalog& layouts, const SpecLimits& limits) {
  Checker c;
  if (!c.Keys(spec, "", {"name", "description", "policies", "evaluate"})) return c.errors;
  c.StringKey(spec, "name", "", 200, true);
  if (auto it = spec.find("description"); it != spec.end() && !it->is_string()) {
    c.Error("description", std::string("expected a string, got ") + TypeName(*it));
  }
  std::vector<Cell> cells;
  const bool has_eval = spec.contains("evaluate");
  if (has_eval) cells = CheckEvaluate(c, spec["evaluate"], layouts, limits);

  long jobs = 0;
  auto pit = spec.find("policies");
  if (pit == spec.end()) {
    c.Error("policies", "required");
  } else if (!pit->is_array() || pit->empty()) {
    c.Error("policies", "expected a non-empty list of policies");
  } else if (static_cast<int>(pit->size()) > limits.max_policies) {
    c.Error("policies", "at most " + std::to_string(limits.max_policies) + " policies");
  } else {
    std::set<std::string> names;
    for (size_t i = 0; i < pit->size(); ++i) {
      const Json& p = (*pit)[i];
      const std::string path = At("policies", i);
      if (!c.Keys(p, path, {"name", "train", "baseline", "model"})) continue;
      if (auto name = c.StringKey(p, "name", path, 100, true); name && !names.insert(*name).second) {
        c.Error(At(path, "name"), "policy name \"" + *name + "\" used twice");
      }
      const bool has_train = p.contains("train"), has_baseline = p.contains("baseline"),
                 has_model = p.contains("model");
      if (int(has_train) + int(has_baseline) + int(has_model) != 1) {
        c.Error(path, "give exactly one of \"train\", \"baseline\" or \"model\"");
        continue;
      }
      long seeds = 1;
      if (has_train) {
        CheckTrain(c, p["train"], At(path, "train"), layouts, limits);
        if (p["train"].is_object() && p["train"].contains("seeds") && p["train"]["seeds"].is_array()) {
          seeds = static_cast<long>(p["train"]["seeds"].size());
        }
        jobs += seeds;
      } else if (has_model) {
        const Json& m = p["model"];
        if (!m.is_string() || !layouts.models.count(m.get<std::string>())) {
          std::string known;
          for (const std::string& n : layouts.models) known += (known.empty() ? "" : ", ") + n;
          c.Error(At(path, "model"), "unknown model (the daemon's models folder has: " +
                                         (known.empty() ? std::string("none") : known) + ")");
        }
        if (!has_eval) c.Error(At(path, "model"), "a model needs an \"evaluate\" section to run in");
      } else {
        const Json& b = p["baseline"];
        if (!b.is_string() || !Baselines().count(b.get<std::string>())) {
          c.Error(At(path, "baseline"), "unknown baseline (known: orca, ros-nav)");
        }
        if (!has_eval) c.Error(At(path, "baseline"), "a baseline needs an \"evaluate\" section to run in");
      }
      jobs += seeds * static_cast<long>(cells.size());
    }
  }
  if (jobs > limits.max_jobs) {
    c.Error("policies", "the experiment expands to " + std::to_string(jobs) + " jobs, more than the limit of " +
                            std::to_string(limits.max_jobs));
  }
  return c.errors;
}

Expansion Expand(const Json& spec, const LayoutCatalog& layouts) {
  Expansion out;
  const std::vector<Cell> cells = Cells(spec, layouts);
  const Json ev = spec.value("evaluate", Json::object());
  const long runs = ev.value("runs", 1L), episodes = ev.value("episodes", 100L), record = ev.value("record", 0L);
  const long eval_seed = ev.value("seed", 1L);

  std::map<std::string, int> by_key;  // dedupe: canonical job work -> index
  auto add = [&](ExpandedJob job, const std::string& key, const std::string& policy) -> int {
    auto it = by_key.find(key);
    if (it != by_key.end()) {
      auto& p = out.jobs[it->second].policies;
      if (std::find(p.begin(), p.end(), policy) == p.end()) p.push_back(policy);
      return it->second;
    }
    job.policies = {policy};
    out.jobs.push_back(std::move(job));
    by_key[key] = static_cast<int>(out.jobs.size()) - 1;
    return static_cast<int>(out.jobs.size()) - 1;
  };

  const Json& policies = spec["policies"];
  for (size_t i = 0; i < policies.size(); ++i) {
    const Json& p = policies[i];
    const std::string name = p["name"];
    const std::string path = At("policies", i);
    // (train job index or -1 for a baseline, seed)
    std::vector<std::pair<int, std::optional<long>>> sources;
    if (p.contains("train")) {
      const Json& t = p["train"];
      std::vector<std::string> names;
      if (t.contains("set")) {
        names = layouts.training_sets.at(t["set"].get<std::string>());
      } else {
        names = t["layouts"].get<std::vector<std::string>>();
      }
      const std::vector<long> seeds = t.value("seeds", std::vector<long>{1});
      for (long seed : seeds) {
        Json js = {{"kind", "train"}, {"seed", seed}, {"layouts", names}};
        for (auto it = t.begin(); it != t.end(); ++it) {
          if (it.key() != "set" && it.key() != "layouts" && it.key() != "seeds") js[it.key()] = it.value();
        }
        const std::string key = js.dump();
        js["name"] = name + "/seed-" + std::to_string(seed);
        ExpandedJob job;
        job.kind = "train";
        job.seed = seed;
        job.spec = std::move(js);
        job.weight = static_cast<double>(t["env_steps"].get<long>());
        job.origin = At(path, "train");
        sources.emplace_back(add(std::move(job), "train " + key, name), seed);
      }
    } else {
      sources.emplace_back(-1, std::nullopt);
    }
    for (const auto& [train_index, seed] : sources) {
      for (const Cell& cell : cells) {
        Json js = {{"kind", "eval"},
                   {"seed", eval_seed},
                   {"cells", Json::array({{{"layout", cell.layout}, {"pedestrians", cell.pedestrians}}})},
                   {"runs", runs},
                   {"episodes", episodes},
                   {"record", record}};
        if (ev.contains("env")) js["env"] = ev["env"];
        ExpandedJob job;
        job.kind = "eval";
        job.seed = seed;
        job.layout = cell.layout;
        job.pedestrians = cell.pedestrians;
        job.weight = static_cast<double>(runs * episodes) * 60.0;  // ~ an episode's steps, no updates
        job.origin = "evaluate";
        job.policy_origin = train_index >= 0 ? At(path, "train") : At(path, p.contains("model") ? "model" : "baseline");
        std::string who;
        if (train_index >= 0) {
          js["policy"] = {{"type", "sac"}, {"path", "policy.json"}};
          job.depends_on = {train_index};
          job.inputs["/policy/path"] = {{"job", train_index}, {"artifact", "policy.json"}};
          who = "job" + std::to_string(train_index);
        } else if (p.contains("model")) {
          js["policy"] = {{"type", "sac"}, {"path", "policy.json"}};
          job.inputs["/policy/path"] = {{"model", p["model"]}, {"artifact", "policy.json"}};
          who = "model " + p["model"].get<std::string>();
        } else {
          js["policy"] = {{"type", "baseline"}, {"name", p["baseline"]}};
          who = "baseline " + p["baseline"].get<std::string>();
        }
        const std::string key = "eval " + who + " " + js.dump();
        js["name"] = name + (seed ? "/seed-" + std::to_string(*seed) : "") + " on " + cell.layout + "/" +
                     std::to_string(cell.pedestrians);
        job.spec = std::move(js);
        add(std::move(job), key, name);
      }
    }
  }
  return out;
}

std::vector<FieldError> ValidateJobs(const Expansion& expansion,
                                     const std::function<Status(const Json& job_spec)>& validate) {
  std::vector<FieldError> errors;
  std::set<std::string> checked;  // one job per origin, kind and policy
  std::set<std::pair<std::string, std::string>> seen;
  for (const auto& job : expansion.jobs) {
    if (!checked.insert(job.origin + " " + job.kind + " " + job.policies.front()).second) continue;
    Json spec = job.spec;
    // The policy file of a SAC eval job exists only once its train job ran: check the rest of the job with a
    // baseline in its place, and ignore what the validator says about that stand-in.
    const bool stand_in = job.kind == "eval" && spec["policy"].value("type", "") == "sac";
    if (stand_in) spec["policy"] = {{"type", "baseline"}, {"name", "orca"}};
    Status s = validate(spec);
    if (s.ok()) continue;
    const std::string& m = s.message();
    // "sac.batch_size: must be ..." -> field origin.sac.batch_size
    const size_t colon = m.find(": ");
    std::string head = colon == std::string::npos ? "" : m.substr(0, colon);
    if (head.find(' ') != std::string::npos) head.clear();
    FieldError e;
    if (head.rfind("policy", 0) == 0 && (head.size() == 6 || head[6] == '.' || head[6] == '[')) {
      if (stand_in) continue;
      e = {job.policy_origin.empty() ? job.origin : job.policy_origin, m.substr(colon + 2)};
    } else if (!head.empty()) {
      e = {At(job.origin, head), m.substr(colon + 2)};
    } else {
      e = {job.origin, m};
    }
    if (seen.insert({e.field, e.message}).second) errors.push_back(e);
  }
  return errors;
}

namespace {

// What EstimateTrainMemory and EstimateCheckpointBytes share: the replay buffer's bytes per transition and
// its capacity, the bytes of the five networks with their gradients and Adam moments, and the training's
// environment steps.
struct TrainSizes {
  double transition_bytes, capacity, net_bytes, env_steps;
};

TrainSizes SizesOf(const Json& train) {
  auto number = [](const Json* obj, const char* key, double fallback) {
    if (!obj || !obj->is_object()) return fallback;
    auto it = obj->find(key);
    return it != obj->end() && it->is_number() && std::isfinite(it->get<double>()) ? std::max(0.0, it->get<double>())
                                                                                  : fallback;
  };
  const Json* sac = train.is_object() && train.contains("sac") ? &train["sac"] : nullptr;
  const double hidden = number(sac, "hidden", 128);
  const double layers = std::max(1.0, number(sac, "hidden_layers", 2));
  const double history = number(sac, "lidar_history", 0);  // previous lidar frames in every observation
  // The critics' state (core/env/critic_state.h), at the end of every stored row.
  const double critic = env::CriticState::Dim(static_cast<int>(std::min(16.0, number(sac, "critic_pedestrians", 0))));
  const double obs = 128 + 16 + 128 * history + critic, act = 2;
  const double inputs = obs + 128 + act;  // with the near-field lidar features
  auto params = [&](double width) { return inputs * width + (layers - 1) * width * width + width * 4; };
  const double critic_hidden = number(sac, "critic_hidden", 0);  // 0: the critics as wide as the actor
  const double critic_width = critic_hidden > 0 ? critic_hidden : hidden;
  // The actor and four critics (two and their targets).
  return {(2 * obs + act + 2) * 4, number(sac, "buffer_size", 150000),
          (params(hidden) + 4 * params(critic_width)) * 4 * 4,
          number(&train, "env_steps", 200000)};
}

}  // namespace

double EstimateTrainMemory(const Json& train) {
  const TrainSizes z = SizesOf(train);
  return z.capacity * z.transition_bytes + z.net_bytes;
}

double EstimateCheckpointBytes(const Json& train) {
  const TrainSizes z = SizesOf(train);
  return std::min(z.capacity, z.env_steps) * z.transition_bytes + z.net_bytes;
}

int JsonNestingDepth(const std::string& text) {
  int depth = 0, max_depth = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      max_depth = std::max(max_depth, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return max_depth;
}

std::string BodyHash(const std::string& body) {
  // FNV-1a 64, twice with different offsets: collisions are irrelevant for a same-key comparison.
  uint64_t a = 1469598103934665603ull, b = 1099511628211ull * 7;
  for (unsigned char ch : body) {
    a = (a ^ ch) * 1099511628211ull;
    b = (b ^ ch) * 1099511628211ull + 0x9e3779b97f4a7c15ull;
  }
  char buf[40];
  std::snprintf(buf, sizeof buf, "%016llx%016llx", static_cast<unsigned long long>(a),
                static_cast<unsigned long long>(b));
  return buf;
}

// An exported model's policy.json says what it was trained on and under which pedestrians ("info"): the
// stored spec keeps that beside the model's name ("model_info"), so that results evaluated with it can be
// read against the paper's rows of the same training (server/report.cc) however the folder changes later.
void AnnotateModels(const std::string& models_dir, Json* spec) {
  if (!spec->contains("policies") || !(*spec)["policies"].is_array()) return;
  for (Json& p : (*spec)["policies"]) {
    if (!p.is_object() || !p.contains("model") || !p["model"].is_string()) continue;
    std::ifstream file(models_dir + "/" + p["model"].get<std::string>() + "/policy.json");
    const Json doc = file ? Json::parse(file, nullptr, false) : Json();
    if (!doc.is_object() || !doc.contains("info") || !doc["info"].is_object()) continue;
    const Json& info = doc["info"];
    Json m = Json::object();
    if (info.contains("layouts") && info["layouts"].is_array()) m["layouts"] = info["layouts"];
    if (info.contains("env") && info["env"].is_object() && info["env"].contains("pedestrians") &&
        info["env"]["pedestrians"].is_object() && info["env"]["pedestrians"].contains("profile")) {
      m["profile"] = info["env"]["pedestrians"]["profile"];
    }
    for (const char* k : {"env_steps", "seed"}) {
      if (info.contains(k)) m[k] = info[k];
    }
    p["model_info"] = std::move(m);
  }
}

}  // namespace socnav::server
