// HttpServer: cpp-httplib's Server with connection handling that slow or many clients cannot starve.
//
// cpp-httplib 0.11 serves each connection on one pool thread for the connection's whole life and bounds
// only single reads (a client sending a header byte a second never times out), and its listen backlog is 5.
// This subclass keeps cpp-httplib's request parsing and routing (Server::process_request) but owns the
// connections:
//   - one poller thread (epoll) holds every open connection while it is idle between requests or while its
//     request line, headers and a small body (Content-Length up to prebuffer_body_bytes, no Expect) arrive;
//     only a request that is complete, or whose body is large or chunked, takes one of the request threads
//     (`connection_threads`). So idle keep-alive connections and clients that trickle their headers cost no
//     thread, and thousands of them (up to `max_connections`) do not delay anyone else's request;
//   - a deadline for the request line and headers of each request (header_timeout_s: on expiry the poller
//     answers 408 and closes), a deadline for its body (body_timeout_s, or upload_timeout_s for routes the
//     body policy marks as uploads), a stall limit for any single read or write (io_timeout_s) and an idle
//     limit between keep-alive requests;
//   - a byte budget for each body, chunked or not: a body over it ends the request (BodyOverBudget() tells
//     the error handler to answer 413) instead of being buffered whole;
//   - a mutating request without Content-Length or Transfer-Encoding has an empty body (curl -X POST sends
//     none; cpp-httplib would wait for the connection to close).
// The listen backlog is raised to 128, and the process's open-file limit to its hard limit so that
// `max_connections` fits in it. Thread-safe as cpp-httplib's Server is.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include <httplib.h>

namespace socnav::server {

struct ConnectionLimits {
  double header_timeout_s = 10;    // request line + headers, per request
  double body_timeout_s = 60;      // a JSON body (at most max_body bytes)
  double upload_timeout_s = 1800;  // an artifact upload (up to --max-artifact, 4 GiB by default)
  double io_timeout_s = 10;        // any single read or write that makes no progress
  double idle_timeout_s = 5;       // keep-alive: wait for the next request on a connection
  int connection_threads = 64;     // requests handled at once; more complete requests wait in a queue
  int max_connections = 4096;      // open connections; one more is closed at accept (bounded by the open-file
                                   // limit, less 256 for the rest of the process)
  size_t prebuffer_body_bytes = 1 << 20;  // bodies up to this Content-Length arrive before a thread is taken
  size_t keep_alive_requests = 1000;
};

// What a request may send as its body, decided once its headers are read.
struct BodyPolicy {
  size_t max_bytes = 1 << 20;  // payload bytes (chunked framing is allowed on top)
  bool upload = false;         // the longer upload deadline applies
};

class HttpServer : public httplib::Server {
 public:
  explicit HttpServer(const ConnectionLimits& limits);
  ~HttpServer() override;

  // Decides the body policy of each request from its method, path and headers (after they are parsed).
  std::function<BodyPolicy(const httplib::Request&)> body_policy;

  // Binds like bind_to_port / bind_to_any_port (port 0: any free port); returns the port or -1.
  int Bind(const std::string& host, int port);

  // On the thread handling a request: its body ran over the policy's byte budget (the read was cut off).
  static bool BodyOverBudget();
  // On the thread handling a request: a deadline or stall ended the read of its headers or body.
  static bool TimedOut();

  // Connections open now: waiting in the poller, queued, or being served.
  size_t OpenConnections() const;
  // The most connections this server keeps open (max_connections within the open-file limit).
  size_t ConnectionCap() const;

 private:
  class Connections;

  // Called by cpp-httplib's accept loop for each accepted socket: hands it to the poller.
  bool process_and_close_socket(socket_t sock) override;

  ConnectionLimits limits_;
  std::unique_ptr<Connections> connections_;
};

}  // namespace socnav::server
