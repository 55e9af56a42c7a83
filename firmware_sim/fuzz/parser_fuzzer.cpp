// SPDX-License-Identifier: MIT
// libFuzzer entry: arbitrary bytes, in arbitrary chunks, into a Board (framer, parser, handlers).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "gritsbot_sim/board.hpp"
#include "gritsbot_sim/json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  (void)gritsbot_sim::parse_json(bytes);
  gritsbot_sim::Board board;
  std::size_t pos = 0;
  double t = 0.0;
  std::string reply;
  while (pos < size) {
    // The first byte of a chunk sets its length, cut at the end of the input; the chunk's last
    // byte, always inside the input, sets how far the clock moves after it.
    const std::size_t chunk = std::min<std::size_t>(1 + (data[pos] % 64), size - pos);
    board.receive(bytes.substr(pos, chunk));
    pos += chunk;
    t += 0.003 * static_cast<double>(data[pos - 1] % 8);
    board.advance_to(t);
    while (board.pop_reply(reply)) {
      if (!gritsbot_sim::parse_json(reply)) std::abort();  // every reply is valid JSON
    }
    if (board.framer().buffered() > gritsbot_sim::Framer::kMaxMessage) std::abort();
  }
  return 0;
}
