#pragma once
// A fixed team of threads for the solid's per-step loops.
//
// A DEM step of the paper layer lasts ~40 us and needs three fork/joins and one barrier. On the
// project's 2-vCPU machine a libgomp fork/join costs ~3 us and a barrier ~1.5 us (a quarter of
// the step), while one cache-line round trip between the cores costs ~0.5 us: here a fork is
// one counter the workers watch, a join one counter the caller watches, a barrier one counter
// and one generation (docs/performance.md, "Threads").
//
// Every wait spins for a while (the next event follows within microseconds when each thread has
// a core), then sleeps on the counter (std::atomic::wait, a futex) until it changes; a thread
// that advances a counter wakes sleepers only when there are any. So a long serial phase of the
// caller (a fluid solve, output) does not keep a core busy, and more threads than cores (or a
// second process beside this one) costs a sleep and a wake per wait instead of a spinning thread
// holding the core the awaited thread needs. With more threads than CPUs the waits sleep at once.
//
// run(f) calls f(t) for t = 0 .. size()-1, t = 0 on the calling thread, and returns when all
// calls have returned; an exception thrown by any of them is rethrown by run (the first one).
// barrier() inside f waits until every thread of the team has reached it: f must not throw
// before its barrier() (the others would wait for ever) — catch, reach the barrier, then skip.
#include <atomic>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace liquefy {

class Team {
 public:
  // n threads including the caller; `cpus`: how many CPUs the process may use (no spinning
  // when n exceeds it)
  Team(int n, int cpus) : n_(n < 1 ? 1 : n), spins_(n <= cpus ? kSpins : 0) {
    workers_.reserve(static_cast<std::size_t>(n_ - 1));
    try {
      for (int t = 1; t < n_; ++t) workers_.emplace_back([this, t] { work(t); });
    } catch (...) {  // (no thread to be had: stop the ones started, then say so)
      stop();
      throw;
    }
  }
  ~Team() { stop(); }
  Team(const Team&) = delete;
  Team& operator=(const Team&) = delete;

  int size() const { return n_; }

  template <class F>
  void run(F&& f) {
    if (n_ == 1) {
      f(0);
      return;
    }
    using Job = std::remove_reference_t<F>;
    job_ = const_cast<void*>(static_cast<const void*>(&f));
    call_ = [](void* job, int t) { (*static_cast<Job*>(job))(t); };
    const std::uint32_t done0 = done_.load(std::memory_order_relaxed);
    advance(gen_);
    guarded(0);
    for (;;) {  // join: every worker advances done_ once
      const std::uint32_t d = done_.load(std::memory_order_acquire);
      if (d - done0 == static_cast<std::uint32_t>(n_ - 1)) break;
      wait_change(done_, d);
    }
    if (error_) {
      std::exception_ptr e = error_;
      error_ = nullptr;
      std::rethrow_exception(e);
    }
  }

  void barrier() {
    const std::uint32_t g = bar_gen_.load(std::memory_order_acquire);
    if (bar_count_.fetch_add(1, std::memory_order_acq_rel) == static_cast<std::uint32_t>(n_ - 1)) {
      bar_count_.store(0, std::memory_order_relaxed);
      advance(bar_gen_);
    } else {
      while (bar_gen_.load(std::memory_order_acquire) == g) wait_change(bar_gen_, g);
    }
  }

 private:
  void stop() {
    stop_.store(true, std::memory_order_relaxed);
    advance(gen_);
    for (auto& w : workers_) w.join();
    workers_.clear();
  }

  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
  }

  // Returns once `a` differs from `old` (or spuriously: callers re-check). Spins first, then
  // registers as a sleeper and sleeps. The sleeper count and the counter are sequentially
  // consistent, so an advance either sees the sleeper or the sleeper sees the advance.
  void wait_change(std::atomic<std::uint32_t>& a, std::uint32_t old) {
    for (int s = 0; s < spins_; ++s) {
      if (a.load(std::memory_order_acquire) != old) return;
      pause();
    }
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    if (a.load(std::memory_order_seq_cst) == old) a.wait(old, std::memory_order_acquire);
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
  }

  void advance(std::atomic<std::uint32_t>& a) {
    a.fetch_add(1, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) a.notify_all();
  }

  void guarded(int t) {
    try {
      call_(job_, t);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (!error_) error_ = std::current_exception();
    }
  }

  void work(int t) {
    std::uint32_t seen = 0;
    for (;;) {
      std::uint32_t g;
      while ((g = gen_.load(std::memory_order_acquire)) == seen) wait_change(gen_, seen);
      seen = g;
      if (stop_.load(std::memory_order_relaxed)) return;
      guarded(t);
      advance(done_);
    }
  }

  // Spin iterations before a wait sleeps: a pause is 10-100 cycles, so 0.02-0.5 ms — longer
  // than a step's serial parts (driver, buoyancy), shorter than a fluid solve or an output write.
  static constexpr int kSpins = 5000;

  const int n_;
  const int spins_;
  std::vector<std::thread> workers_;
  void* job_ = nullptr;
  void (*call_)(void*, int) = nullptr;
  std::exception_ptr error_;
  std::mutex error_mutex_;
  std::atomic<bool> stop_{false};
  alignas(64) std::atomic<std::uint32_t> gen_{0};
  alignas(64) std::atomic<std::uint32_t> done_{0};
  alignas(64) std::atomic<std::uint32_t> bar_count_{0};
  alignas(64) std::atomic<std::uint32_t> bar_gen_{0};
  alignas(64) std::atomic<int> sleepers_{0};
};

}  // namespace liquefy
