#include "server/http_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>

namespace socnav::server {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsLeft(Clock::time_point deadline) {
  return std::chrono::duration<double>(deadline - Clock::now()).count();
}

// Waits for `events` on the socket for at most `seconds`; > 0 ready, 0 timed out, < 0 error.
int WaitSocket(int sock, short events, double seconds) {
  if (seconds <= 0) return 0;
  pollfd p{sock, events, 0};
  int rc;
  do {
    rc = ::poll(&p, 1, static_cast<int>(std::ceil(seconds * 1000.0)));
  } while (rc < 0 && errno == EINTR);
  if (rc > 0 && (p.revents & (POLLERR | POLLNVAL))) return -1;
  return rc;
}

void AddressOf(int sock, bool peer, std::string& ip, int& port) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  const int rc = peer ? getpeername(sock, reinterpret_cast<sockaddr*>(&addr), &len)
                      : getsockname(sock, reinterpret_cast<sockaddr*>(&addr), &len);
  if (rc != 0) return;
  char buf[INET6_ADDRSTRLEN] = {0};
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    inet_ntop(AF_INET, &a->sin_addr, buf, sizeof buf);
    port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    inet_ntop(AF_INET6, &a->sin6_addr, buf, sizeof buf);
    port = ntohs(a->sin6_port);
  }
  ip = buf;
}

// The state of the request being handled on this thread (one connection per thread at a time).
struct RequestState {
  bool over_budget = false;
  bool timed_out = false;
};
thread_local RequestState t_request;

// One connection: buffered reads under a deadline and a byte budget, writes under a stall limit.
class DeadlineStream : public httplib::Stream {
 public:
  DeadlineStream(int sock, const ConnectionLimits& limits) : sock_(sock), limits_(limits) {}

  // A new request starts: its request line and headers must arrive by the header deadline.
  void BeginRequest() {
    deadline_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(limits_.header_timeout_s));
    budget_ = SIZE_MAX;
    counting_ = false;
  }
  // The headers are in: the body has until `seconds` from now and at most `bytes` raw bytes.
  void BeginBody(double seconds, size_t bytes) {
    deadline_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    budget_ = bytes;
    counting_ = true;
  }
  bool Buffered() const { return begin_ < end_; }

  bool is_readable() const override {
    return Buffered() || WaitSocket(sock_, POLLIN, std::min(limits_.io_timeout_s, SecondsLeft(deadline_))) > 0;
  }
  bool is_writable() const override { return WaitSocket(sock_, POLLOUT, limits_.io_timeout_s) > 0; }

  ssize_t read(char* ptr, size_t size) override {
    if (counting_) {
      if (budget_ == 0) {
        t_request.over_budget = true;
        return -1;
      }
      size = std::min(size, budget_);
    }
    if (!Buffered()) {
      const ssize_t n = Fill();
      if (n <= 0) return n;
    }
    const size_t n = std::min(size, end_ - begin_);
    std::memcpy(ptr, buf_ + begin_, n);
    begin_ += n;
    if (counting_) budget_ -= n;
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, size_t size) override {
    size_t done = 0;
    while (done < size) {
      const ssize_t n = ::send(sock_, ptr + done, size - done, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        done += static_cast<size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        if (WaitSocket(sock_, POLLOUT, limits_.io_timeout_s) > 0) continue;
      }
      return done > 0 ? static_cast<ssize_t>(done) : -1;
    }
    return static_cast<ssize_t>(done);
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override { AddressOf(sock_, true, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { AddressOf(sock_, false, ip, port); }
  socket_t socket() const override { return sock_; }

 private:
  // Reads what the socket has into the buffer, waiting within the current deadline and the stall limit.
  ssize_t Fill() {
    begin_ = end_ = 0;
    while (true) {
      const ssize_t n = ::recv(sock_, buf_, sizeof buf_, MSG_DONTWAIT);
      if (n > 0) {
        end_ = static_cast<size_t>(n);
        return n;
      }
      if (n == 0) return 0;
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
      const double left = SecondsLeft(deadline_);
      if (left <= 0 || WaitSocket(sock_, POLLIN, std::min(limits_.io_timeout_s, left)) <= 0) {
        t_request.timed_out = true;
        return -1;
      }
    }
  }

  int sock_;
  const ConnectionLimits& limits_;
  char buf_[4096];
  size_t begin_ = 0, end_ = 0;
  Clock::time_point deadline_ = Clock::now();
  size_t budget_ = SIZE_MAX;
  bool counting_ = false;
};

}  // namespace

HttpServer::HttpServer(const ConnectionLimits& limits) : limits_(limits) {
  const size_t threads = static_cast<size_t>(std::max(2, limits_.connection_threads));
  new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  set_keep_alive_max_count(limits_.keep_alive_requests);
  set_tcp_nodelay(true);  // small JSON answers on keep-alive connections: no 40 ms delayed-ACK stalls
}

int HttpServer::Bind(const std::string& host, int port) {
  if (port == 0) {
    port = bind_to_any_port(host);
    if (port < 0) return -1;
  } else if (!bind_to_port(host, port)) {
    return -1;
  }
  // cpp-httplib listens with a backlog of 5: a burst of connections would be refused. listen() again on a
  // listening socket only changes its backlog.
  ::listen(svr_sock_, 128);
  return port;
}

bool HttpServer::BodyOverBudget() { return t_request.over_budget; }
bool HttpServer::TimedOut() { return t_request.timed_out; }

bool HttpServer::process_and_close_socket(socket_t sock) {
  DeadlineStream strm(sock, limits_);
  bool ret = false;
  size_t left = limits_.keep_alive_requests;
  while (left > 0) {
    // Wait for the next request, in slices so that a stopping server is noticed.
    const auto idle_end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(limits_.idle_timeout_s));
    bool ready = strm.Buffered();
    while (!ready && svr_sock_ != INVALID_SOCKET) {
      const double wait = std::min(0.25, SecondsLeft(idle_end));
      if (wait <= 0) break;
      const int rc = WaitSocket(sock, POLLIN, wait);
      if (rc < 0) break;
      ready = rc > 0;
    }
    if (!ready || svr_sock_ == INVALID_SOCKET) break;
    t_request = RequestState{};
    strm.BeginRequest();
    bool closed = false;
    ret = process_request(strm, left == 1, closed, [&](httplib::Request& req) {
      const bool chunked = req.get_header_value("Transfer-Encoding").find("chunked") != std::string::npos;
      if (!req.has_header("Content-Length") && !chunked && req.method != "GET" && req.method != "HEAD" &&
          req.method != "OPTIONS") {
        req.set_header("Content-Length", "0");
      }
      const BodyPolicy policy = body_policy ? body_policy(req) : BodyPolicy{};
      // Chunk framing: a size line and CRLFs per chunk, and a trailer.
      const size_t framing = chunked ? policy.max_bytes / 8 + 65536 : 0;
      strm.BeginBody(policy.upload ? limits_.upload_timeout_s : limits_.body_timeout_s, policy.max_bytes + framing);
    });
    if (!ret || closed || t_request.over_budget || t_request.timed_out) break;
    --left;
  }
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
  return ret;
}

}  // namespace socnav::server
