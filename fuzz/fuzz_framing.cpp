// libFuzzer target: scrubplan::robot::FrameSplitter, the byte stream fed in pseudo-random splits
// (chosen by a generator seeded from the input, pieces of 1 to 64 bytes) under three limit sets
// (defaults; crlf_ends_unclosed; 64-byte messages nested at most 4 deep). Invariants: the events
// are the same, in the same order, whatever the split; every message starts with '{', ends with
// a closing bracket and fits the limit; after reset() nothing is partial or pending.
#include <string>
#include <vector>

#include "fuzz_check.hpp"
#include "scrubplan/robot/framing.hpp"

namespace {
using scrubplan::robot::FrameEvent;
using scrubplan::robot::FrameSplitter;
using scrubplan::robot::FramingLimits;

void drain(FrameSplitter& s, std::vector<FrameEvent>& out) {
  while (auto e = s.next()) out.push_back(std::move(*e));
}

void run(std::string_view stream, const FramingLimits& limits) {
  using scrubplan::fuzz::check;
  FrameSplitter whole(limits);
  std::vector<FrameEvent> a;
  whole.feed(stream);
  drain(whole, a);

  FrameSplitter split(limits);
  std::vector<FrameEvent> b;
  std::uint32_t x = 2166136261u;  // FNV-1a of the input seeds the split sizes (xorshift)
  for (const char c : stream) x = (x ^ static_cast<unsigned char>(c)) * 16777619u;
  std::size_t pos = 0;
  while (pos < stream.size()) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    const std::size_t n = std::min<std::size_t>(1 + x % 64, stream.size() - pos);
    split.feed(stream.substr(pos, n));
    pos += n;
    if (x & 0x100u) drain(split, b);  // take the events now and then, not only at the end
  }
  drain(split, b);

  check(a.size() == b.size(), "the same number of events whatever the split");
  for (std::size_t i = 0; i < a.size(); ++i) {
    check(a[i].kind == b[i].kind && a[i].text == b[i].text, "the same events whatever the split");
    if (a[i].is_message()) {
      // The depth counts {} and [] alike (framing.hpp: JSON validity is the decoder's), so
      // "{\"a\":[1}]" ends at its ']': a message ends with either closing bracket.
      check(!a[i].text.empty() && a[i].text.front() == '{' &&
                (a[i].text.back() == '}' || a[i].text.back() == ']'),
            "a message is one bracketed run from '{'");
      check(a[i].text.size() <= limits.max_message_bytes, "a message fits the limit");
    } else {
      check(!a[i].text.empty(), "an error says what");
    }
  }
  check(whole.partial() == split.partial(), "the same partial state");
  whole.reset();
  check(!whole.partial() && !whole.next(), "nothing after reset");
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view stream = scrubplan::fuzz::bytes(data, size);
  run(stream, FramingLimits{});
  FramingLimits crlf;
  crlf.crlf_ends_unclosed = true;
  run(stream, crlf);
  FramingLimits small;
  small.max_message_bytes = 64;
  small.max_depth = 4;
  run(stream, small);
  return 0;
}
