// SPDX-License-Identifier: MIT
#include "gritsbot_sim/framer.hpp"

#include <limits>

namespace gritsbot_sim {

namespace {

bool is_space(char ch) { return ch == ' ' || ch == '\t' || ch == '\r' || ch == '\n'; }

}  // namespace

void Framer::reset() {
  parsing_ = false;
  in_object_ = false;
  oversize_ = false;
  in_string_ = false;
  escape_ = false;
  depth_ = 0;
  buffer_.clear();
}

double Framer::idle_deadline() const {
  return parsing_ ? last_byte_time_ + kIdleTimeout : std::numeric_limits<double>::infinity();
}

void Framer::poll(double now, std::vector<Frame>& out) {
  if (parsing_ && now >= idle_deadline()) {
    reset();
    out.push_back({FrameKind::kTimeout, {}});
  }
}

void Framer::feed(std::string_view bytes, double now, std::vector<Frame>& out) {
  if (bytes.empty()) return;
  poll(now, out);
  last_byte_time_ = now;
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    const char ch = bytes[i];
    bool done = false;
    if (!in_object_) {
      if (is_space(ch)) {
        parsing_ = true;  // the parser skips whitespace and waits for the next byte
        continue;
      }
      if (ch != '{') {
        reset();
        out.push_back({FrameKind::kGarbage, {}});
        done = true;
      } else {
        parsing_ = true;
        in_object_ = true;
        depth_ = 1;
        buffer_.assign(1, ch);
        continue;
      }
    } else {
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
      } else if (ch == '}' && --depth_ == 0) {
        if (oversize_) {
          out.push_back({FrameKind::kOversize, {}});
        } else {
          out.push_back({FrameKind::kMessage, std::move(buffer_)});
        }
        reset();
        done = true;
      }
    }
    if (done && clear_per_read_) {
      // The next read starts with Serial3.clear(): what is already buffered is lost.
      cleared_ += bytes.size() - i - 1;
      return;
    }
  }
}

}  // namespace gritsbot_sim
