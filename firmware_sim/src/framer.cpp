// SPDX-License-Identifier: MIT
#include "gritsbot_sim/framer.hpp"

#include <limits>

namespace gritsbot_sim {

void Framer::reset() {
  in_message_ = false;
  oversize_ = false;
  in_string_ = false;
  escape_ = false;
  depth_ = 0;
  buffer_.clear();
}

double Framer::idle_deadline() const {
  return in_message_ ? last_byte_time_ + kIdleTimeout : std::numeric_limits<double>::infinity();
}

void Framer::poll(double now, std::vector<Frame>& out) {
  if (in_message_ && now >= idle_deadline()) {
    reset();
    out.push_back({FrameKind::kTimeout, {}});
  }
}

void Framer::feed(std::string_view bytes, double now, std::vector<Frame>& out) {
  if (bytes.empty()) return;
  poll(now, out);
  for (const char ch : bytes) {
    if (!in_message_) {
      if (ch != '{') continue;  // everything between messages is discarded
      in_message_ = true;
      depth_ = 1;
      buffer_.assign(1, ch);
      continue;
    }
    if (!oversize_) {
      if (buffer_.size() < kMaxMessage) {
        buffer_.push_back(ch);
      } else {
        oversize_ = true;
        buffer_.clear();
        buffer_.shrink_to_fit();
      }
    }
    if (in_string_) {
      if (escape_) {
        escape_ = false;
      } else if (ch == '\\') {
        escape_ = true;
      } else if (ch == '"') {
        in_string_ = false;
      }
      continue;
    }
    if (ch == '"') {
      in_string_ = true;
    } else if (ch == '{') {
      ++depth_;
    } else if (ch == '}') {
      if (--depth_ == 0) {
        if (oversize_) {
          out.push_back({FrameKind::kOversize, {}});
        } else {
          out.push_back({FrameKind::kMessage, std::move(buffer_)});
        }
        reset();
      }
    }
  }
  last_byte_time_ = now;
}

}  // namespace gritsbot_sim
