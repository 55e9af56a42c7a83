// SPDX-License-Identifier: MIT
#pragma once

#include <algorithm>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "nidmpc/detail/validate.hpp"

namespace nidmpc::detail {

/// A fixed pool: `threads - 1` worker threads created once in the constructor, plus the calling
/// thread. run(task) calls task(part) for every part in [0, threads) once, part 0 on the caller,
/// and returns when all have returned; nothing is created or allocated per run (the task is
/// passed by pointer, not as a std::function). If parts throw, run rethrows the lowest part's
/// exception after every part has finished, and the pool stays usable. Not reentrant: one run at
/// a time.
class ThreadPool {
 public:
  explicit ThreadPool(int threads) {
    if (threads < 1) throw_invalid("threads", std::to_string(threads), "an integer >= 1");
    errors_.resize(static_cast<std::size_t>(threads));
    workers_.reserve(static_cast<std::size_t>(threads - 1));
    for (int part = 1; part < threads; ++part) workers_.emplace_back([this, part] { work(part); });
  }

  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    start_.notify_all();
    for (auto& w : workers_) w.join();
  }

  int threads() const { return static_cast<int>(errors_.size()); }

  /// The pool size for `tasks` tasks asked to run on `threads` threads: 0 means
  /// std::thread::hardware_concurrency() (at least 1), and never more threads than tasks.
  /// Throws std::invalid_argument naming tasks (< 1) or threads (< 0).
  static int size_for(int tasks, int threads) {
    if (tasks < 1) throw_invalid("robots", std::to_string(tasks), "an integer >= 1");
    if (threads < 0) throw_invalid("threads", std::to_string(threads), "an integer >= 0");
    if (threads == 0) threads = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    return std::min(threads, tasks);
  }

  template <class Task>
  void run(Task& task) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      call_ = [](void* t, int part) { (*static_cast<Task*>(t))(part); };
      task_ = &task;
      pending_ = static_cast<int>(workers_.size());
      ++generation_;
    }
    start_.notify_all();
    execute(0);
    {
      std::unique_lock<std::mutex> lock(mutex_);
      done_.wait(lock, [this] { return pending_ == 0; });
      task_ = nullptr;
    }
    for (auto& e : errors_) {
      if (e) {
        std::exception_ptr first = e;
        for (auto& f : errors_) f = nullptr;
        std::rethrow_exception(first);
      }
    }
  }

 private:
  void execute(int part) {
    try {
      call_(task_, part);
    } catch (...) {
      errors_[static_cast<std::size_t>(part)] = std::current_exception();
    }
  }

  void work(int part) {
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        start_.wait(lock, [&] { return stopping_ || generation_ != seen; });
        if (stopping_) return;
        seen = generation_;
      }
      execute(part);
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (--pending_ == 0) done_.notify_one();
      }
    }
  }

  std::mutex mutex_;
  std::condition_variable start_, done_;
  void (*call_)(void*, int) = nullptr;
  void* task_ = nullptr;
  int pending_ = 0;
  std::uint64_t generation_ = 0;
  bool stopping_ = false;
  std::vector<std::exception_ptr> errors_;  // one slot per part, written by that part only
  std::vector<std::thread> workers_;
};

}  // namespace nidmpc::detail
