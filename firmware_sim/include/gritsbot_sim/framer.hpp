// SPDX-License-Identifier: MIT
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace gritsbot_sim {

/// Splits a byte stream into requests the way the boards' ArduinoJson 5 `parseObject(Stream)`
/// consumes it (docs/protocol.md, "Framing"): a message runs from '{' to its matching '}' (braces
/// inside strings do not count); whitespace before it starts a parse that waits for more bytes; any
/// other byte outside a message fails the parse at once (a garbage frame, answered with an empty
/// reply). A parse left open for kIdleTimeout (the Stream timeout) ends in a timeout frame. On the
/// UART boards (clear_per_read) the input still buffered when a parse returns is dropped, as
/// `Serial3.clear()` at the top of every read does. Invariant: buffered() <= kMaxMessage.
class Framer {
 public:
  /// Bytes kept of one message (memory bound only: the board's limit is its parse pool, checked
  /// after parsing). A longer message is read to its end and answered empty.
  static constexpr std::size_t kMaxMessage = 8192;
  static constexpr double kIdleTimeout = 1.0;  ///< s the parser waits for each next byte

  enum class FrameKind {
    kMessage,   ///< a complete message; text holds it
    kOversize,  ///< a message longer than kMaxMessage ended; text is empty
    kTimeout,   ///< a parse was abandoned after kIdleTimeout; text is empty
    kGarbage,   ///< a byte that cannot start a message (not '{', not whitespace); text is empty
  };
  struct Frame {
    FrameKind kind;
    std::string text;
  };

  explicit Framer(bool clear_per_read = false) : clear_per_read_(clear_per_read) {}

  /// Consumes bytes that arrived at time now (s) in one read; appends every frame they complete.
  void feed(std::string_view bytes, double now, std::vector<Frame>& out);
  /// Abandons an open parse once kIdleTimeout has passed since its last byte.
  void poll(double now, std::vector<Frame>& out);
  /// Time at which poll would abandon the open parse, or +infinity.
  double idle_deadline() const;

  /// True while a parse is open (the firmware's loop is blocked inside it).
  bool in_message() const { return parsing_; }
  std::size_t buffered() const { return buffer_.size(); }
  /// Bytes dropped by the clear before each read (UART boards).
  std::uint64_t cleared() const { return cleared_; }
  bool clear_per_read() const { return clear_per_read_; }
  void reset();

 private:
  bool clear_per_read_ = false;
  bool parsing_ = false;    // a parse is open (whitespace seen, or inside a message)
  bool in_object_ = false;  // the opening '{' has been read
  bool oversize_ = false;
  bool in_string_ = false;
  bool escape_ = false;
  std::uint64_t depth_ = 0;
  std::uint64_t cleared_ = 0;
  double last_byte_time_ = 0.0;
  std::string buffer_;
};

}  // namespace gritsbot_sim
