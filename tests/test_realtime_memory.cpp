// Tests of scrubplan/realtime/realtime_memory.hpp against the kernel's own count of the page faults
// a thread takes (getrusage RUSAGE_THREAD, minor faults): a fresh thread's first 8 MiB buffer
// faults on every page before keep_heap(), and on almost none after it (the buffer comes from heap
// pages keep_heap touched; the "before" is measured in a forked child). glibc and Linux only; a
// sanitizer's allocator ignores mallopt, so under ASan/TSan only the report's consistency is
// checked.
#include "scrubplan/realtime/realtime_memory.hpp"

#include <catch2/catch.hpp>
#include <cstddef>
#include <thread>
#include <vector>

#if defined(__linux__)
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#endif

namespace {

constexpr std::size_t kBuffer = std::size_t(8) << 20;

#if defined(__linux__)
// Minor page faults of a fresh thread that allocates and zero-fills kBuffer bytes.
[[maybe_unused]] long faults_of_fresh_thread() {
  long faults = -1;
  std::thread t([&faults] {
    rusage before{}, after{};
    getrusage(RUSAGE_THREAD, &before);
    std::vector<char> buffer(kBuffer, 1);
    volatile char sink = buffer[kBuffer / 2];
    (void)sink;
    getrusage(RUSAGE_THREAD, &after);
    faults = after.ru_minflt - before.ru_minflt;
  });
  t.join();
  return faults;
}

// The same in a child process (fork), so that this process's allocator stays untouched by it:
// glibc hands a thread an arena once and keeps it for later threads.
[[maybe_unused]] long faults_of_fresh_thread_in_child() {
  int fd[2];
  if (pipe(fd) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    const long f = faults_of_fresh_thread();
    const ssize_t n = write(fd[1], &f, sizeof f);
    _exit(n == ssize_t(sizeof f) ? 0 : 1);
  }
  close(fd[1]);
  long f = -1;
  if (pid < 0 || read(fd[0], &f, sizeof f) != ssize_t(sizeof f)) f = -1;
  close(fd[0]);
  int status = 0;
  if (pid > 0) waitpid(pid, &status, 0);
  return f;
}
#endif

}  // namespace

TEST_CASE("keep_heap: a fresh thread's buffers come from pages already touched") {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  // The sanitizer's allocator serves malloc, so the fault counts say nothing of keep_heap; what
  // it reports must still be true: heap touched only when tuned, nothing locked unasked, and
  // under ASan, whose mallopt answers -1 (compiler-rt's interceptor), not tuned at all.
  const auto r = scrubplan::keep_heap(std::size_t(32) << 20);
  INFO("sanitizer allocator: keep_heap reported tuned = " << r.tuned);
  CHECK(r.reserved == (r.tuned ? std::size_t(32) << 20 : 0));
  CHECK_FALSE(r.locked);
#if defined(__SANITIZE_ADDRESS__)
  CHECK_FALSE(r.tuned);
#endif
#elif defined(__linux__) && defined(__GLIBC__)
  const long pages = long(kBuffer / 4096);
  const long cold = faults_of_fresh_thread_in_child();
  INFO("before keep_heap: " << cold << " faults for " << pages << " pages");
  CHECK(cold >= pages * 3 / 4);
  const auto r = scrubplan::keep_heap(std::size_t(32) << 20);
  REQUIRE(r.tuned);
  CHECK(r.reserved == std::size_t(32) << 20);
  CHECK_FALSE(r.locked);  // not asked
  const long warm = faults_of_fresh_thread();
  INFO("after keep_heap: " << warm << " faults");
  CHECK(warm <= pages / 20);
  // And again: freed memory stays in the process.
  CHECK(faults_of_fresh_thread() <= pages / 20);
#else
  const auto r = scrubplan::keep_heap(std::size_t(1) << 20);
  CHECK_FALSE(r.tuned);
#endif
}
