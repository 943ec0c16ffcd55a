// scrubplan/realtime/spsc_queue.hpp — a bounded lock-free single-producer single-consumer FIFO (the
// paper's interpolation-point queue, Fig. 8).
//
// A ring of 2^k slots with two monotonically increasing 64-bit counters: `tail` (written only by
// the producer) and `head` (written only by the consumer), each on its own cache line, each side
// keeping a cached copy of the other's counter so that the shared line is read only when the
// cached value says full (producer) or empty (consumer). Release stores publish a slot, acquire
// loads consume it; no locks, no allocation after construction, no system call. Exactly one
// thread may push and exactly one may pop; size() and empty() may be called from either (their
// answer is a snapshot).
//
// T must be default-constructible and move-assignable (the slots are constructed up front);
// popping moves the element out and leaves the slot's moved-from value to be overwritten.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <new>
#include <utility>
#include <vector>

#include "scrubplan/error.hpp"

namespace scrubplan {

template <typename T>
class SpscQueue {
 public:
  /// A queue that holds at least `capacity` elements (rounded up to a power of two).
  /// @throws scrubplan::Error if capacity is 0 or above 2^30.
  explicit SpscQueue(std::size_t capacity) {
    detail::require(capacity > 0 && capacity <= (std::size_t(1) << 30),
                    "SpscQueue: capacity must be in [1, 2^30], got ", capacity);
    std::size_t n = 1;
    while (n < capacity) n <<= 1;
    slots_.resize(n);
    mask_ = n - 1;
  }
  SpscQueue(const SpscQueue&) = delete;
  SpscQueue& operator=(const SpscQueue&) = delete;

  std::size_t capacity() const { return slots_.size(); }

  /// Producer: appends `value` unless the queue is full (then `value` is left untouched).
  bool try_push(T&& value) { return emplace_impl(std::move(value)); }
  bool try_push(const T& value) { return emplace_impl(value); }

  /// Consumer: moves the oldest element into `out`; false (and `out` untouched) when empty.
  bool try_pop(T& out) {
    const std::uint64_t h = head_.value.load(std::memory_order_relaxed);
    if (h == tail_cache_) {
      tail_cache_ = tail_.value.load(std::memory_order_acquire);
      if (h == tail_cache_) return false;
    }
    out = std::move(slots_[h & mask_]);
    head_.value.store(h + 1, std::memory_order_release);
    return true;
  }

  /// Either side: the number of elements at the instant of the call (a snapshot).
  std::size_t size() const {
    const std::uint64_t h = head_.value.load(std::memory_order_acquire);
    const std::uint64_t t = tail_.value.load(std::memory_order_acquire);
    return t >= h ? static_cast<std::size_t>(t - h) : 0;
  }
  bool empty() const { return size() == 0; }

 private:
  template <typename U>
  bool emplace_impl(U&& value) {
    const std::uint64_t t = tail_.value.load(std::memory_order_relaxed);
    if (t - head_cache_ >= slots_.size()) {
      head_cache_ = head_.value.load(std::memory_order_acquire);
      if (t - head_cache_ >= slots_.size()) return false;
    }
    slots_[t & mask_] = std::forward<U>(value);
    tail_.value.store(t + 1, std::memory_order_release);
    return true;
  }

  // 64 bytes: the common x86-64 / AArch64 line (std::hardware_destructive_interference_size is
  // not reliably available in GCC 12 without a warning).
  struct alignas(64) Counter {
    std::atomic<std::uint64_t> value{0};
  };

  std::vector<T> slots_;
  std::size_t mask_ = 0;
  Counter head_;                              // consumer writes
  alignas(64) std::uint64_t tail_cache_ = 0;  // consumer's copy of tail
  Counter tail_;                              // producer writes
  alignas(64) std::uint64_t head_cache_ = 0;  // producer's copy of head
};

}  // namespace scrubplan
