// SPDX-License-Identifier: MIT
#pragma once

#include <poll.h>

#include <cstddef>
#include <string>
#include <vector>

namespace gritsbot_sim {

/// TCP server on 127.0.0.1 that sends newline-delimited frames to every client. Bytes from
/// clients are discarded; a client more than kMaxPending bytes behind is dropped. At most
/// kMaxClients are served: a new client beyond that closes the longest-connected one, so a
/// connection is never refused and forgotten or idle connections cannot lock a new client out.
class TrackerServer {
 public:
  static constexpr std::size_t kMaxPending = 256 * 1024;
  static constexpr std::size_t kMaxClients = 64;

  TrackerServer() = default;
  ~TrackerServer();
  TrackerServer(const TrackerServer&) = delete;
  TrackerServer& operator=(const TrackerServer&) = delete;

  /// Binds and listens; port 0 picks an ephemeral port. Throws std::runtime_error.
  void open(int port);
  int port() const { return port_; }

  /// Appends this server's descriptors to fds (remember where with first_index).
  void add_poll_fds(std::vector<pollfd>& fds);
  /// Handles the revents of the descriptors add_poll_fds appended, starting at fds[first].
  void handle_poll(const std::vector<pollfd>& fds, std::size_t first);
  /// Queues line (which must end with '\n') to every client and sends what the sockets take.
  void broadcast(const std::string& line);
  std::size_t client_count() const { return clients_.size(); }
  void close_all();

 private:
  struct Client {
    int fd;
    std::string pending;
  };
  void flush(Client& c);
  void accept_clients();

  int listen_fd_ = -1;
  int port_ = 0;
  std::vector<Client> clients_;
  std::size_t polled_clients_ = 0;
};

}  // namespace gritsbot_sim
