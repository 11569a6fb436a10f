// socnav-report: the reproduction ledger (docs/reproduction-method.md) from finished experiments.
//
//   socnav-report --data DIR [--experiments exp-1,exp-2 | --all] [--export OUTDIR] [--out FILE.md] [--json FILE]
//   socnav-report --exported DIR[,DIR...] [--out FILE.md] [--json FILE]
//
// --data reads a socnavd data folder (its SQLite store; a running daemon may keep writing); --exported reads
// experiments written by --export (DIR/<experiment>/spec.json and results.json, or one such folder), so that
// the report can be regenerated from files committed to the repository; --export also writes trainings.json
// (each training job's seed, state, attempts, times and perf summary: wall time, update time, BLAS kernels),
// which the report does not read. Both may be given together.
// --paper replaces the bundled configs/paper/results.csv. --note TEXT is a paragraph under the title (the
// report's "note"): what the ledger covers. Without --out the Markdown goes to stdout.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "server/report.h"
#include "server/results.h"
#include "server/store.h"

namespace fs = std::filesystem;
using namespace socnav::server;
using socnav::Status;

namespace {

const char* kUsage =
    "usage: socnav-report [--data DIR [--experiments exp-1,exp-2 | --all] [--export OUTDIR]]\n"
    "                     [--exported DIR[,DIR...]] [--paper results.csv] [--note TEXT] [--out FILE.md]\n"
    "                     [--json FILE.json]\n"
    "The reproduction ledger: every cell of the paper's tables beside our figures, verdicts per cell and claim\n"
    "(docs/reproduction-method.md). --data reads a socnavd data folder; --exported reads folders holding\n"
    "spec.json and results.json per experiment (what --export writes). --note adds a paragraph under the title\n"
    "(what the ledger covers). Markdown goes to --out (default stdout).";

Status ReadText(const std::string& path, std::string* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::Error(path + ": cannot read");
  std::stringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return Status::Ok();
}

Status ReadJson(const std::string& path, Json* out) {
  std::string text;
  if (Status s = ReadText(path, &text); !s.ok()) return s;
  try {
    *out = Json::parse(text);
  } catch (const std::exception& e) {
    return Status::Error(path + ": not JSON: " + e.what());
  }
  return Status::Ok();
}

Status WriteText(const std::string& path, const std::string& text) {
  const fs::path p(path);
  std::error_code ec;
  if (p.has_parent_path()) fs::create_directories(p.parent_path(), ec);
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return Status::Error(path + ": cannot write");
    f << text;
    if (!f) return Status::Error(path + ": write failed");
  }
  fs::rename(tmp, path, ec);
  return ec ? Status::Error(path + ": " + ec.message()) : Status::Ok();
}

// What the store knows of an experiment's trainings, for --export: per training job its policy, seed, state,
// attempts, when its first attempt started and when it finished, and its perf summary where it has one (the
// worker's perf.json artifact: wall time, update time and BLAS kernels of the attempt that finished it; a
// resumed training's earlier attempts are not in it).
Json Trainings(Store& store, const std::string& experiment) {
  Json out = Json::array();
  const auto id = ParseId(experiment, "exp");
  if (!id) return out;
  for (const JobRow& j : store.ExperimentJobs(*id)) {
    if (j.kind != "train") continue;
    Json t = {{"job", JobName(j.id)},
              {"policy", j.policies.empty() ? Json() : j.policies[0]},
              {"seed", j.seed ? Json(*j.seed) : Json()},
              {"state", j.state},
              {"attempts", j.attempts},
              {"started_at", j.started_at ? Json(*j.started_at) : Json()},
              {"finished_at", j.finished_at ? Json(*j.finished_at) : Json()},
              {"perf", Json()}};
    for (const ArtifactRow& a : store.Artifacts(j.id)) {
      if (a.name != "perf.json") continue;
      Json perf;
      if (ReadJson(a.path, &perf).ok()) t["perf"] = perf;
    }
    out.push_back(std::move(t));
  }
  return out;
}

// One exported experiment folder (spec.json + results.json).
Status ReadExported(const fs::path& dir, std::vector<report::ExperimentData>* out) {
  report::ExperimentData e;
  e.id = dir.filename().string();
  e.source = dir.string();
  if (Status s = ReadJson((dir / "spec.json").string(), &e.spec); !s.ok()) return s;
  if (Status s = ReadJson((dir / "results.json").string(), &e.results); !s.ok()) return s;
  if (e.results.is_object() && e.results.contains("experiment") && e.results["experiment"].is_string()) {
    e.id = e.results["experiment"].get<std::string>();
  }
  out->push_back(std::move(e));
  return Status::Ok();
}

Status ReadExportedTree(const std::string& root, std::vector<report::ExperimentData>* out) {
  const fs::path dir(root);
  if (!fs::is_directory(dir)) return Status::Error(root + ": not a folder");
  if (fs::exists(dir / "spec.json")) return ReadExported(dir, out);
  std::vector<fs::path> subs;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_directory() && fs::exists(entry.path() / "spec.json")) subs.push_back(entry.path());
  }
  if (subs.empty()) return Status::Error(root + ": no <experiment>/spec.json below it");
  std::sort(subs.begin(), subs.end());
  for (const auto& s : subs) {
    if (Status st = ReadExported(s, out); !st.ok()) return st;
  }
  return Status::Ok();
}

int Fail(const std::string& message) {
  std::cerr << "socnav-report: " << message << "\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string data, ids, exported, paper_path, out_md, out_json, export_dir, note;
  bool all = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](std::string* v) {
      if (i + 1 >= argc) return false;
      *v = argv[++i];
      return true;
    };
    bool ok = true;
    if (a == "--help" || a == "-h") {
      std::cout << kUsage << "\n";
      return 0;
    } else if (a == "--data") {
      ok = value(&data);
    } else if (a == "--experiments") {
      ok = value(&ids);
    } else if (a == "--all") {
      all = true;
    } else if (a == "--exported") {
      ok = value(&exported);
    } else if (a == "--paper") {
      ok = value(&paper_path);
    } else if (a == "--out") {
      ok = value(&out_md);
    } else if (a == "--json") {
      ok = value(&out_json);
    } else if (a == "--export") {
      ok = value(&export_dir);
    } else if (a == "--note") {
      ok = value(&note);
    } else {
      return Fail("unknown argument \"" + a + "\"\n" + kUsage);
    }
    if (!ok) return Fail(a + " needs a value");
  }
  if (data.empty() && exported.empty()) return Fail("give --data DIR or --exported DIR\n" + std::string(kUsage));
  if (!data.empty() && ids.empty() && !all) return Fail("with --data, name --experiments exp-1,... or --all");
  if (all && !ids.empty()) return Fail("--all and --experiments exclude each other");
  if (!export_dir.empty() && data.empty()) return Fail("--export needs --data");

  std::string csv = report::BundledPaperTable();
  if (!paper_path.empty()) {
    if (Status s = ReadText(paper_path, &csv); !s.ok()) return Fail(s.message());
  }
  auto paper = report::ParsePaperTable(csv);
  if (!paper.ok()) return Fail(paper.status().message());

  std::vector<report::ExperimentData> experiments;
  try {
    if (!data.empty()) {
      if (!fs::exists(fs::path(data) / "socnav.db")) return Fail(data + ": no socnav.db (not a socnavd data folder)");
      Store store(data, Store::Access::kReader);  // the daemon may be running on it
      auto stored = StoredExperiments(store, all ? "" : ids, "socnavd store " + data);
      if (!stored.ok()) return Fail(stored.status().message());
      for (auto& e : *stored) {
        if (!export_dir.empty()) {
          const fs::path dir = fs::path(export_dir) / e.id;
          e.source = dir.string();
          Json trainings = Trainings(store, e.id);
          for (const auto& [name, body] : {std::pair{"spec.json", &e.spec}, std::pair{"results.json", &e.results},
                                           std::pair{"trainings.json", &trainings}}) {
            if (Status s = WriteText((dir / name).string(), body->dump(1) + "\n"); !s.ok()) return Fail(s.message());
          }
        }
        experiments.push_back(std::move(e));
      }
    }
  } catch (const std::exception& e) {
    return Fail(data + ": " + e.what());
  }
  if (!exported.empty()) {
    std::stringstream ss(exported);
    std::string dir;
    while (std::getline(ss, dir, ',')) {
      if (dir.empty()) continue;
      if (Status s = ReadExportedTree(dir, &experiments); !s.ok()) return Fail(s.message());
    }
  }
  for (const auto& e : experiments) {
    if (Status s = report::CheckExperiment(e); !s.ok()) return Fail(s.message());
  }

  Json rep = report::BuildReport(*paper, experiments);
  if (!note.empty()) rep["note"] = note;
  const std::string md = report::RenderMarkdown(rep);
  if (!out_json.empty()) {
    if (Status s = WriteText(out_json, rep.dump(1) + "\n"); !s.ok()) return Fail(s.message());
  }
  if (out_md.empty()) {
    std::cout << md;
  } else if (Status s = WriteText(out_md, md); !s.ok()) {
    return Fail(s.message());
  }
  std::cerr << "socnav-report: " << experiments.size() << " experiments";
  for (const auto& g : rep["profiles"]) {
    std::cerr << "; profile " << g["profile"].get<std::string>() << ": cells " << g["cells"].dump() << ", claims "
              << g["claims_summary"].dump();
  }
  std::cerr << "\n";
  return 0;
}
