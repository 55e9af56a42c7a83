// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace gritsbot_sim {

/// Splits a byte stream into top-level JSON objects by brace matching (docs/protocol.md §2).
/// Invariant: buffered() <= kMaxMessage whatever is fed.
class Framer {
 public:
  static constexpr std::size_t kMaxMessage = 2048;  ///< bytes from '{' to '}' inclusive
  static constexpr double kIdleTimeout = 1.0;       ///< s of silence that abandons a message

  enum class FrameKind {
    kMessage,   ///< a complete message; text holds it
    kOversize,  ///< a message longer than kMaxMessage ended; text is empty
    kTimeout,   ///< a message was abandoned after kIdleTimeout; text is empty
  };
  struct Frame {
    FrameKind kind;
    std::string text;
  };

  /// Consumes bytes that arrived at time now (s); appends every frame they complete.
  void feed(std::string_view bytes, double now, std::vector<Frame>& out);
  /// Abandons an open message once kIdleTimeout has passed since its last byte.
  void poll(double now, std::vector<Frame>& out);
  /// Time at which poll would abandon the open message, or +infinity.
  double idle_deadline() const;

  bool in_message() const { return in_message_; }
  std::size_t buffered() const { return buffer_.size(); }
  void reset();

 private:
  bool in_message_ = false;
  bool oversize_ = false;
  bool in_string_ = false;
  bool escape_ = false;
  std::uint64_t depth_ = 0;
  double last_byte_time_ = 0.0;
  std::string buffer_;
};

}  // namespace gritsbot_sim
