#include "server/http_server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <chrono>
#include <cstring>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <vector>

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

Clock::time_point After(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

// One connection while a request thread has it: buffered reads under a deadline and a byte budget, writes
// under a stall limit. Starts with what the poller already read.
class DeadlineStream : public httplib::Stream {
 public:
  DeadlineStream(int sock, const ConnectionLimits& limits, std::string buffered)
      : sock_(sock), limits_(limits), buf_(std::move(buffered)) {}

  // A new request starts: its request line and headers must arrive by `deadline`.
  void BeginRequest(Clock::time_point deadline) {
    deadline_ = deadline;
    budget_ = SIZE_MAX;
    counting_ = false;
  }
  // The headers are in: the body has until `seconds` from now and at most `bytes` raw bytes.
  void BeginBody(double seconds, size_t bytes) {
    deadline_ = After(seconds);
    budget_ = bytes;
    counting_ = true;
  }
  bool Buffered() const { return begin_ < buf_.size(); }
  // A copy of the bytes read past the current request.
  std::string Pending() const { return buf_.substr(begin_); }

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
    const size_t n = std::min(size, buf_.size() - begin_);
    std::memcpy(ptr, buf_.data() + begin_, n);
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
    buf_.resize(4096);
    begin_ = 0;
    while (true) {
      const ssize_t n = ::recv(sock_, buf_.data(), buf_.size(), MSG_DONTWAIT);
      if (n > 0) {
        buf_.resize(static_cast<size_t>(n));
        return n;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) {
        buf_.clear();
        return n == 0 ? 0 : -1;
      }
      const double left = SecondsLeft(deadline_);
      if (left <= 0 || WaitSocket(sock_, POLLIN, std::min(limits_.io_timeout_s, left)) <= 0) {
        t_request.timed_out = true;
        buf_.clear();
        return -1;
      }
    }
  }

  int sock_;
  const ConnectionLimits& limits_;
  std::string buf_;
  size_t begin_ = 0;
  Clock::time_point deadline_ = Clock::now();
  size_t budget_ = SIZE_MAX;
  bool counting_ = false;
};

// Request heads longer than this are handed to a request thread as they are (cpp-httplib rejects them).
constexpr size_t kMaxHead = 64 << 10;

bool EqualsNoCase(const char* a, size_t n, const char* b) {
  if (std::strlen(b) != n) return false;
  for (size_t i = 0; i < n; ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != b[i]) return false;
  }
  return true;
}

// What the poller needs of a request head: where it ends and how its body is framed.
struct Head {
  size_t size = 0;                      // bytes up to and including the blank line
  std::optional<size_t> content_length;  // absent or unreadable: none
  bool chunked_or_expect = false;       // Transfer-Encoding or Expect present: a thread reads the body
};

// Parses the head at the start of `buf` (empty lines before the request line are skipped, as cpp-httplib
// does not; they only make the head longer); nullopt while it is incomplete.
std::optional<Head> ParseHead(const std::string& buf) {
  const size_t end = buf.find("\r\n\r\n");
  if (end == std::string::npos) return std::nullopt;
  Head h;
  h.size = end + 4;
  size_t line = buf.find("\r\n");  // past the request line
  while (line != std::string::npos && line < end) {
    const size_t from = line + 2, to = buf.find("\r\n", from);
    const size_t colon = buf.find(':', from);
    if (colon != std::string::npos && colon < to) {
      const char* name = buf.data() + from;
      const size_t len = colon - from;
      size_t v = colon + 1;
      while (v < to && (buf[v] == ' ' || buf[v] == '\t')) ++v;
      if (EqualsNoCase(name, len, "content-length")) {
        size_t value = 0;
        bool ok = v < to;
        for (size_t i = v; i < to && ok; ++i) {
          const char c = buf[i];
          if (c == ' ' || c == '\t') break;
          ok = std::isdigit(static_cast<unsigned char>(c)) && value < (SIZE_MAX / 10 - 10);
          value = value * 10 + static_cast<size_t>(c - '0');
        }
        h.content_length = ok ? std::optional<size_t>(value) : std::nullopt;
        if (!ok) h.chunked_or_expect = true;  // let cpp-httplib answer it
      } else if (EqualsNoCase(name, len, "transfer-encoding") || EqualsNoCase(name, len, "expect")) {
        h.chunked_or_expect = true;
      }
    }
    line = to;
  }
  return h;
}

// A best-effort answer to a connection the poller gives up on: it must not block the poller.
void SendAndClose(int sock, const char* answer) {
  if (answer) {
    [[maybe_unused]] const ssize_t n = ::send(sock, answer, std::strlen(answer), MSG_NOSIGNAL | MSG_DONTWAIT);
  }
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
}

// The open-file limit this process may use for connections: raised to the hard limit (at most 1 << 20).
size_t OpenFileBudget() {
  rlimit r{};
  if (getrlimit(RLIMIT_NOFILE, &r) != 0) return 1024;
  const rlim_t want = std::min<rlim_t>(r.rlim_max, rlim_t{1} << 20);
  if (r.rlim_cur < want) {
    rlimit raised = r;
    raised.rlim_cur = want;
    if (setrlimit(RLIMIT_NOFILE, &raised) == 0) r = raised;
  }
  return static_cast<size_t>(r.rlim_cur);
}

// cpp-httplib's accept loop hands each socket to a TaskQueue: this one runs the hand-over to the poller right
// there, on the accept thread, and stops the poller when the accept loop ends.
class HandOver : public httplib::TaskQueue {
 public:
  explicit HandOver(std::function<void()> on_shutdown) : on_shutdown_(std::move(on_shutdown)) {}
  void enqueue(std::function<void()> fn) override { fn(); }
  void shutdown() override { on_shutdown_(); }

 private:
  std::function<void()> on_shutdown_;
};

}  // namespace

// Every open connection of one HttpServer: the poller thread owns those that wait (idle, or receiving a
// request head and small body); the request threads own those whose request is being handled. A connection
// is in exactly one place, so a socket is closed exactly once.
class HttpServer::Connections {
 public:
  Connections(HttpServer& server, const ConnectionLimits& limits)
      : server_(server), limits_(limits), pool_(static_cast<size_t>(std::max(2, limits.connection_threads))) {
    epoll_ = epoll_create1(EPOLL_CLOEXEC);
    wake_ = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.fd = wake_;
    epoll_ctl(epoll_, EPOLL_CTL_ADD, wake_, &ev);
    thread_ = std::thread([this] { Loop(); });
  }
  ~Connections() { Stop(); }

  // A socket from accept. Over the cap it is answered 503 and closed.
  void Add(int sock, size_t cap) {
    if (stopping_ || open_.load() >= cap) {
      SendAndClose(sock, "HTTP/1.1 503 Service Unavailable\r\nConnection: close\r\nContent-Length: 0\r\n\r\n");
      return;
    }
    ++open_;
    auto c = std::make_unique<Conn>();
    c->sock = sock;
    c->deadline = After(limits_.header_timeout_s);  // a new connection is expected to send a request soon
    Hand(std::move(c));
  }

  // Closes every connection the poller holds and waits for the requests being handled.
  void Stop() {
    if (stopping_.exchange(true)) return;
    Wake();
    if (thread_.joinable()) thread_.join();
    pool_.shutdown();
    std::lock_guard lock(mutex_);
    for (auto& c : incoming_) Close(c->sock);
    incoming_.clear();
    ::close(wake_);
    ::close(epoll_);
  }

  size_t Open() const { return open_.load(); }

 private:
  struct Conn {
    int sock = -1;
    std::string buf;                // received, not yet handled
    Clock::time_point deadline;     // of the head (or the small body) being received, or of the idle wait
    bool receiving = false;         // a request has begun (false: idle between requests)
    bool body_wait = false;         // its head is in; a small body is still arriving
    bool eof = false;               // the peer shut its side down (what it sent may still be a request)
    size_t served = 0;              // requests answered on this connection
  };

  void Close(int sock) {
    SendAndClose(sock, nullptr);
    --open_;
  }

  void Wake() {
    const uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(wake_, &one, sizeof one);
  }

  // Gives a connection to the poller (from the accept thread or a request thread).
  void Hand(std::unique_ptr<Conn> c) {
    {
      std::lock_guard lock(mutex_);
      if (!stopping_) {
        incoming_.push_back(std::move(c));
        c = nullptr;
      }
    }
    if (c) {
      Close(c->sock);
      return;
    }
    Wake();
  }

  // The request at the head of the buffer can be handled by a thread now: complete (with its body when that
  // is small), or its body is large, chunked or awaits 100-continue, or its head is over kMaxHead.
  bool Ready(Conn& c) {
    if (c.buf.empty()) return false;
    const std::optional<Head> h = ParseHead(c.buf);
    if (!h) return c.buf.size() >= kMaxHead;
    if (h->chunked_or_expect || !h->content_length || *h->content_length > limits_.prebuffer_body_bytes) return true;
    if (c.buf.size() >= h->size + *h->content_length) return true;
    if (!c.body_wait) {
      c.body_wait = true;
      c.deadline = After(limits_.body_timeout_s);
    }
    return false;
  }

  // Reads what the socket has (stopping at a head and small body's worth, which Ready() then reports); false
  // when the socket failed. The peer's end of stream sets c.eof.
  bool Receive(Conn& c) {
    char chunk[16384];
    while (true) {
      const ssize_t n = ::recv(c.sock, chunk, sizeof chunk, MSG_DONTWAIT);
      if (n > 0) {
        if (!c.receiving) {
          c.receiving = true;
          c.deadline = After(limits_.header_timeout_s);
        }
        c.buf.append(chunk, static_cast<size_t>(n));
        if (c.buf.size() >= kMaxHead + limits_.prebuffer_body_bytes) return true;
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return true;
      if (n == 0) {
        c.eof = true;
        return true;
      }
      return false;
    }
  }

  void Dispatch(std::unique_ptr<Conn> c) {
    Conn* raw = c.release();
    pool_.enqueue([this, raw] { Serve(std::unique_ptr<Conn>(raw)); });
  }

  // The poller: waits on every held connection and on the wake-up event; hands complete requests to the
  // request threads; closes connections whose deadline passed (408 when a request had begun).
  void Loop() {
    std::unordered_map<int, std::unique_ptr<Conn>> held;
    std::vector<epoll_event> events(256);
    auto last_sweep = Clock::now();
    while (!stopping_) {
      const int n = epoll_wait(epoll_, events.data(), static_cast<int>(events.size()), 100);
      std::vector<std::unique_ptr<Conn>> arrived;
      {
        std::lock_guard lock(mutex_);
        arrived.swap(incoming_);
      }
      for (int i = 0; i < n; ++i) {
        const int fd = events[static_cast<size_t>(i)].data.fd;
        if (fd == wake_) {
          uint64_t v;
          [[maybe_unused]] const ssize_t r = ::read(wake_, &v, sizeof v);
          continue;
        }
        auto it = held.find(fd);
        if (it == held.end()) continue;
        Conn& c = *it->second;
        const bool open = Receive(c);
        const bool ready = open && Ready(c);
        if (!open || ready || c.eof) {
          epoll_ctl(epoll_, EPOLL_CTL_DEL, fd, nullptr);
          std::unique_ptr<Conn> taken = std::move(it->second);
          held.erase(it);
          if (ready) {
            Dispatch(std::move(taken));
          } else {
            Close(taken->sock);
          }
        }
      }
      for (auto& c : arrived) {
        if (Ready(*c)) {
          Dispatch(std::move(c));
          continue;
        }
        epoll_event ev{};
        ev.events = EPOLLIN | EPOLLRDHUP;
        ev.data.fd = c->sock;
        if (epoll_ctl(epoll_, EPOLL_CTL_ADD, c->sock, &ev) != 0) {
          Close(c->sock);
          continue;
        }
        const int fd = c->sock;
        held[fd] = std::move(c);
      }
      const auto now = Clock::now();
      if (now - last_sweep >= std::chrono::milliseconds(100)) {
        last_sweep = now;
        for (auto it = held.begin(); it != held.end();) {
          if (it->second->deadline > now) {
            ++it;
            continue;
          }
          epoll_ctl(epoll_, EPOLL_CTL_DEL, it->first, nullptr);
          SendAndClose(it->first, it->second->receiving
                                      ? "HTTP/1.1 408 Request Timeout\r\nConnection: close\r\nContent-Length: 0\r\n\r\n"
                                      : nullptr);
          --open_;
          it = held.erase(it);
        }
      }
    }
    for (auto& [fd, c] : held) Close(fd);
  }

  // On a request thread: handles the connection's requests while they are complete in its buffer, then
  // gives the connection back to the poller (or closes it).
  void Serve(std::unique_ptr<Conn> c) {
    DeadlineStream strm(c->sock, limits_, std::move(c->buf));
    while (true) {
      t_request = RequestState{};
      strm.BeginRequest(c->deadline);  // dispatched only with a request begun: its head's deadline
      const bool last = c->served + 1 >= limits_.keep_alive_requests;
      bool closed = false;
      const bool ok = server_.process_request(strm, last, closed, [&](httplib::Request& req) {
        const bool chunked = req.get_header_value("Transfer-Encoding").find("chunked") != std::string::npos;
        if (!req.has_header("Content-Length") && !chunked && req.method != "GET" && req.method != "HEAD" &&
            req.method != "OPTIONS") {
          req.set_header("Content-Length", "0");
        }
        const BodyPolicy policy = server_.body_policy ? server_.body_policy(req) : BodyPolicy{};
        // Chunk framing: a size line and CRLFs per chunk, and a trailer.
        const size_t framing = chunked ? policy.max_bytes / 8 + 65536 : 0;
        strm.BeginBody(policy.upload ? limits_.upload_timeout_s : limits_.body_timeout_s, policy.max_bytes + framing);
      });
      ++c->served;
      if (!ok || closed || last || t_request.over_budget || t_request.timed_out || stopping_) {
        Close(c->sock);
        return;
      }
      // A pipelined request already in the buffer is handled here; anything else waits in the poller.
      c->buf = strm.Pending();
      c->receiving = !c->buf.empty();
      c->body_wait = false;
      c->deadline = After(c->receiving ? limits_.header_timeout_s : limits_.idle_timeout_s);
      if (c->receiving && Ready(*c)) {
        c->buf.clear();
        continue;
      }
      if (c->eof) {
        Close(c->sock);
        return;
      }
      Hand(std::move(c));
      return;
    }
  }

  HttpServer& server_;
  const ConnectionLimits& limits_;
  httplib::ThreadPool pool_;
  int epoll_ = -1;
  int wake_ = -1;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Conn>> incoming_;  // handed over, not yet taken by the poller
  std::atomic<size_t> open_{0};
  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

namespace {
size_t g_file_budget = 0;  // the open-file limit, raised once per process
std::once_flag g_file_budget_once;
}  // namespace

HttpServer::HttpServer(const ConnectionLimits& limits) : limits_(limits) {
  std::call_once(g_file_budget_once, [] { g_file_budget = OpenFileBudget(); });
  new_task_queue = [this] {
    connections_ = std::make_unique<Connections>(*this, limits_);
    return new HandOver([this] { connections_->Stop(); });
  };
  set_keep_alive_max_count(limits_.keep_alive_requests);
  set_tcp_nodelay(true);  // small JSON answers on keep-alive connections: no 40 ms delayed-ACK stalls
}

HttpServer::~HttpServer() {
  if (connections_) connections_->Stop();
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

size_t HttpServer::OpenConnections() const { return connections_ ? connections_->Open() : 0; }

size_t HttpServer::ConnectionCap() const {
  const size_t files = g_file_budget > 512 ? g_file_budget - 256 : g_file_budget / 2;
  return std::min(static_cast<size_t>(std::max(1, limits_.max_connections)), files);
}

bool HttpServer::process_and_close_socket(socket_t sock) {
  if (!connections_) {
    ::close(sock);
    return false;
  }
  connections_->Add(sock, ConnectionCap());
  return true;
}

}  // namespace socnav::server
