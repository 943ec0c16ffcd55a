// scrubplan/realtime/realtime_memory.hpp — keeping the first frame's planning off page faults.
//
// The first touch of a page costs a page fault: about 12–14 µs on the VMs this was measured on
// (docs/PERFORMANCE.md). glibc gives every new thread its own malloc arena, fresh from mmap, and
// hands large freed blocks straight back to the kernel, so the producer thread of a stream faults
// on every page its first frame's buffers touch: ~320 faults, and scrubplan-run's time to first
// command was 6.7 ms instead of 1.5 ms. keep_heap() applies the usual real-time rules (those of the
// PREEMPT_RT guide "memory for real-time applications"): one arena for every thread, freed memory
// kept in the process (no trimming of the heap top, no mmap for large blocks), and `reserve`
// bytes of heap touched once now, so that later allocations, on any thread, reuse touched pages.
// Optionally it also locks the pages mapped by then, the kept heap among them, in RAM
// (mlockall(MCL_CURRENT); needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK, and is reported
// when refused).
//
// Call it once, early, before starting threads. Process-wide. glibc only: elsewhere (or under a
// sanitizer, whose allocator ignores mallopt) it does nothing and says so.
#pragma once

#include <cstddef>
#include <cstdlib>

#if defined(__GLIBC__)
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace scrubplan {

/// What keep_heap() could do.
struct HeapReport {
  bool tuned = false;        ///< one arena, no trimming, no mmap for large blocks
  std::size_t reserved = 0;  ///< bytes of heap touched and kept
  bool locked = false;       ///< mlockall succeeded (when asked)
};

/// See the file comment. `reserve`: bytes of heap to touch now and keep (0: none).
inline HeapReport keep_heap(std::size_t reserve, bool lock = false) {
  HeapReport r;
#if defined(__GLIBC__)
  r.tuned = mallopt(M_ARENA_MAX, 1) == 1 && mallopt(M_MMAP_MAX, 0) == 1 &&
            mallopt(M_TRIM_THRESHOLD, -1) == 1;
  if (r.tuned && reserve > 0) {
    if (auto* p = static_cast<volatile char*>(std::malloc(reserve))) {
      const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
      for (std::size_t i = 0; i < reserve; i += page) p[i] = 0;
      std::free(const_cast<char*>(p));
      r.reserved = reserve;
    }
  }
  // The pages mapped now, the kept heap among them; not MCL_FUTURE, which would fault in every
  // later mapping whole at its creation (each thread's 8 MB stack: milliseconds on these VMs).
  if (lock) r.locked = mlockall(MCL_CURRENT) == 0;
#else
  (void)reserve;
  (void)lock;
#endif
  return r;
}

}  // namespace scrubplan
