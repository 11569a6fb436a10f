// The REST API of docs/api.md on a cpp-httplib server: routes, auth, body caps, problem+json errors.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>

#include <httplib.h>

#include "server/http_server.h"
#include "server/job_validator.h"
#include "server/logging.h"
#include "server/options.h"
#include "server/results.h"
#include "server/scheduler.h"
#include "server/spec.h"
#include "server/store.h"

namespace socnav::server {

struct LayoutInfo {
  Json summary;  // {"name", "description", "default_pedestrians", "max_pedestrians", "test"}
  Json drawing;  // GET /v1/layouts/{name}
};

// What the handlers share. Everything referenced must outlive the HTTP server.
struct Service {
  ServerOptions options;
  Store* store = nullptr;
  Scheduler* scheduler = nullptr;
  JobValidator* validator = nullptr;
  LayoutCatalog catalog;
  std::map<std::string, LayoutInfo> layouts;
  double started_at = 0;
  int port = 0;         // the API's port (Host checks)
  int worker_port = 0;  // the worker listener's port, 0 if none

  // Submits with the same Idempotency-Key are serialised, so that concurrent retries validate once and all
  // find the one experiment the first created.
  std::mutex keys_mutex;
  std::map<std::string, std::weak_ptr<std::mutex>> key_locks;

  std::mutex counters_mutex;
  std::map<int, int64_t> responses_by_status;

  CurveCache curve_cache;  // GET /v1/experiments/{id}/curves: downsampled series until they grow

  RateLimiter log_limiter;                  // daemon messages that a fault could repeat many times a second
  std::unique_ptr<RotatingLog> request_log;  // DATA/logs/requests.log unless quiet
};

// Problems that make the daemon unhealthy now (a recent storage fault, a nearly full disk); empty: healthy.
std::vector<std::string> HealthProblems(Store& store, const ServerOptions& options);

// Reads the shipped layouts into the catalog and the drawing cache (socnav_layout).
void LoadLayouts(Service& service);
// The folders of `dir` that hold a policy.json (plain names only), as the models folder is now: each submit
// validates against it (catalog.models is filled per request), so a model exported while the daemon runs is
// found without a restart.
std::set<std::string> ScanModels(const std::string& dir);
// Whether `name` (a plain name: letters, digits, '_', '-', '.', not starting with '.') is a folder of `dir`
// holding a policy.json: ScanModels' rule for one name.
bool IsModel(const std::string& dir, const std::string& name);

void RegisterRoutes(HttpServer& server, Service& service);

// The OpenAPI 3 document of the whole API (GET /v1/openapi.json).
const std::string& OpenApiDocument();

}  // namespace socnav::server
