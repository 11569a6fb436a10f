#include "core/eval/stats.h"

#include <algorithm>
#include <cmath>

namespace socnav::eval {
namespace {

constexpr double kZ95 = 1.959963984540054;

nlohmann::json IntervalJson(const Interval& i) { return nlohmann::json::array({i.lo, i.hi}); }

Interval Percent(const Interval& i) { return {100.0 * i.lo, 100.0 * i.hi}; }

Status ReadCount(const nlohmann::json& j, const char* key, const std::string& path, long* out) {
  if (!j.contains(key)) return Status::Error(path + "." + key + ": required");
  const auto& v = j.at(key);
  if (!v.is_number()) return Status::Error(path + "." + key + ": expected a number");
  const double d = v.get<double>();
  if (d < 0 || d != std::floor(d)) return Status::Error(path + "." + key + ": must be a non-negative integer");
  *out = static_cast<long>(d);
  return Status::Ok();
}

Status ReadSum(const nlohmann::json& j, const char* key, const std::string& path, double* out) {
  if (!j.contains(key)) return Status::Error(path + "." + key + ": required");
  const auto& v = j.at(key);
  if (!v.is_number()) return Status::Error(path + "." + key + ": expected a number");
  *out = v.get<double>();
  if (!std::isfinite(*out) || *out < 0) return Status::Error(path + "." + key + ": must be finite and >= 0");
  return Status::Ok();
}

}  // namespace

nlohmann::json RunCounts::ToJson() const {
  return {{"run", run},
          {"episodes", episodes},
          {"success", success},
          {"pedestrian_collision", pedestrian_collision},
          {"obstacle_collision", obstacle_collision},
          {"timeout", timeout},
          {"pso_sum", pso_sum},
          {"pso_sumsq", pso_sumsq},
          {"path_length_sum", path_length_sum},
          {"time_to_goal_sum", time_to_goal_sum}};
}

Result<RunCounts> RunCounts::FromJson(const nlohmann::json& j, const std::string& path) {
  if (!j.is_object()) return Status::Error(path + ": expected an object");
  static const char* kKeys[] = {"run", "episodes", "success", "pedestrian_collision", "obstacle_collision",
                                "timeout", "pso_sum", "pso_sumsq", "path_length_sum", "time_to_goal_sum"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find_if(std::begin(kKeys), std::end(kKeys), [&](const char* k) { return it.key() == k; }) ==
        std::end(kKeys)) {
      return Status::Error(path + "." + it.key() + ": unknown key");
    }
  }
  RunCounts r;
  long run = 0;
  if (j.contains("run")) {
    if (Status s = ReadCount(j, "run", path, &run); !s.ok()) return s;
  }
  r.run = static_cast<int>(run);
  for (auto [key, out] : {std::pair{"episodes", &r.episodes}, std::pair{"success", &r.success},
                          std::pair{"pedestrian_collision", &r.pedestrian_collision},
                          std::pair{"obstacle_collision", &r.obstacle_collision},
                          std::pair{"timeout", &r.timeout}}) {
    if (Status s = ReadCount(j, key, path, out); !s.ok()) return s;
  }
  for (auto [key, out] : {std::pair{"pso_sum", &r.pso_sum}, std::pair{"pso_sumsq", &r.pso_sumsq},
                          std::pair{"path_length_sum", &r.path_length_sum},
                          std::pair{"time_to_goal_sum", &r.time_to_goal_sum}}) {
    if (Status s = ReadSum(j, key, path, out); !s.ok()) return s;
  }
  if (r.success + r.pedestrian_collision + r.obstacle_collision + r.timeout != r.episodes) {
    return Status::Error(path + ": success + pedestrian_collision + obstacle_collision + timeout = " +
                         std::to_string(r.success + r.pedestrian_collision + r.obstacle_collision + r.timeout) +
                         " but episodes = " + std::to_string(r.episodes));
  }
  return r;
}

RunCounts& RunCounts::operator+=(const RunCounts& o) {
  episodes += o.episodes;
  success += o.success;
  pedestrian_collision += o.pedestrian_collision;
  obstacle_collision += o.obstacle_collision;
  timeout += o.timeout;
  pso_sum += o.pso_sum;
  pso_sumsq += o.pso_sumsq;
  path_length_sum += o.path_length_sum;
  time_to_goal_sum += o.time_to_goal_sum;
  return *this;
}

Interval WilsonInterval(long k, long n, double z) {
  assert(n >= 0 && k >= 0 && k <= n);
  if (n == 0) return {0.0, 1.0};
  const double nn = static_cast<double>(n);
  const double p = static_cast<double>(k) / nn;
  const double z2 = z * z;
  const double denom = 1.0 + z2 / nn;
  const double centre = (p + z2 / (2.0 * nn)) / denom;
  const double half = z * std::sqrt(p * (1.0 - p) / nn + z2 / (4.0 * nn * nn)) / denom;
  // Exact ends at k == 0 and k == n (the formula gives them up to rounding).
  return {k == 0 ? 0.0 : std::max(0.0, centre - half), k == n ? 1.0 : std::min(1.0, centre + half)};
}

CellSummary Summarize(const std::vector<RunCounts>& runs) {
  CellSummary s;
  RunCounts total;
  for (const RunCounts& r : runs) {
    total += r;
    s.S_runs.push_back(r.episodes > 0 ? 100.0 * static_cast<double>(r.success) / r.episodes : 0.0);
  }
  s.runs = static_cast<int>(runs.size());
  s.episodes = total.episodes;
  const long n = total.episodes;
  const long collisions = total.pedestrian_collision + total.obstacle_collision;
  auto pct = [n](long k) { return n > 0 ? 100.0 * static_cast<double>(k) / n : 0.0; };
  s.S = pct(total.success);
  s.C = pct(collisions);
  s.PC = pct(total.pedestrian_collision);
  s.OC = pct(total.obstacle_collision);
  s.TO = pct(total.timeout);
  s.S_ci = Percent(WilsonInterval(total.success, n));
  s.C_ci = Percent(WilsonInterval(collisions, n));
  s.PC_ci = Percent(WilsonInterval(total.pedestrian_collision, n));
  s.OC_ci = Percent(WilsonInterval(total.obstacle_collision, n));
  s.TO_ci = Percent(WilsonInterval(total.timeout, n));
  if (n > 0) {
    const double mean = total.pso_sum / n;
    s.PSO = mean;
    double var = n > 1 ? (total.pso_sumsq - n * mean * mean) / (n - 1) : 0.0;
    var = std::max(var, 0.0);
    const double half = kZ95 * std::sqrt(var / n);
    s.PSO_ci = {std::max(0.0, mean - half), mean + half};
  }
  if (total.success > 0) {
    s.path_length = total.path_length_sum / total.success;
    s.time_to_goal = total.time_to_goal_sum / total.success;
  }
  if (s.S_runs.size() > 1) {
    double m = 0;
    for (double v : s.S_runs) m += v;
    m /= s.S_runs.size();
    double ss = 0;
    for (double v : s.S_runs) ss += (v - m) * (v - m);
    s.S_run_std = std::sqrt(ss / (s.S_runs.size() - 1));
  }
  return s;
}

nlohmann::json CellSummary::ToJson() const {
  return {{"runs", runs},
          {"episodes", episodes},
          {"S", S},
          {"C", C},
          {"PC", PC},
          {"OC", OC},
          {"TO", TO},
          {"PSO", PSO},
          {"S_ci", IntervalJson(S_ci)},
          {"C_ci", IntervalJson(C_ci)},
          {"PC_ci", IntervalJson(PC_ci)},
          {"OC_ci", IntervalJson(OC_ci)},
          {"TO_ci", IntervalJson(TO_ci)},
          {"PSO_ci", IntervalJson(PSO_ci)},
          {"path_length", path_length},
          {"time_to_goal", time_to_goal},
          {"S_runs", S_runs},
          {"S_run_std", S_run_std}};
}

Result<CellSummary> SummarizeJson(const nlohmann::json& runs_array, const std::string& path) {
  if (!runs_array.is_array()) return Status::Error(path + ": expected an array");
  std::vector<RunCounts> runs;
  for (size_t i = 0; i < runs_array.size(); ++i) {
    auto r = RunCounts::FromJson(runs_array[i], path + "[" + std::to_string(i) + "]");
    if (!r.ok()) return r.status();
    runs.push_back(*r);
  }
  return Summarize(runs);
}

namespace {
double Quantile(const std::vector<double>& sorted, double q) {
  const double pos = q * static_cast<double>(sorted.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(sorted.size() - 1, i + 1);
  return sorted[i] + (pos - static_cast<double>(i)) * (sorted[j] - sorted[i]);
}
}  // namespace

nlohmann::json LayoutDistribution(std::vector<double> values) {
  nlohmann::json out = {{"layouts", values.size()}};
  if (values.empty()) {
    for (const char* k : {"mean", "median", "q25", "q75", "p10", "worst_decile_mean", "min"}) out[k] = nullptr;
    return out;
  }
  std::sort(values.begin(), values.end());
  const size_t worst = std::max<size_t>(1, values.size() / 10);
  double worst_mean = 0, mean = 0;
  for (size_t i = 0; i < worst; ++i) worst_mean += values[i] / static_cast<double>(worst);
  for (double v : values) mean += v / static_cast<double>(values.size());
  out["mean"] = mean;
  out["median"] = Quantile(values, 0.5);
  out["q25"] = Quantile(values, 0.25);
  out["q75"] = Quantile(values, 0.75);
  out["p10"] = Quantile(values, 0.1);
  out["worst_decile_mean"] = worst_mean;
  out["min"] = values.front();
  return out;
}

}  // namespace socnav::eval
