// SPDX-License-Identifier: MIT
// A sweep that answers from results supplied for exact inputs, and defers the others: how
// FleetSolver fills SIMD lanes from many robots' solver calls (see FleetSolver).
#pragma once

#include <cstring>
#include <utility>

#include "nidmpc/sweep.hpp"

namespace nidmpc::detail {

/// The results of one robot's call, for exact inputs, and the one request that call is waiting
/// for. Held by the fleet (one per lane being filled), lent to a robot's ReplaySweep for the
/// time of its call.
template <class Sweep, int kCapacity>
struct ReplayCache {
  using State = typename Sweep::State;
  using Param = typename Sweep::Param;
  using Result = typename Sweep::Result;

  struct Input {
    State x0;
    double t0 = 0.0;
    Param p;
    double dt = 0.0;
  };
  struct Entry {
    Input in;
    Result result;
    bool scalar = false;  // the lanes did not return kOk: evaluate with the scalar sweep
  };

  Entry entries[kCapacity];
  int size = 0;
  int cursor = 0;  // where the next evaluation of a replayed call is expected
  Input request;
  bool requested = false;

  /// A new call: no results, no request.
  void clear() {
    size = 0;
    cursor = 0;
    requested = false;
  }
  /// Before the call runs again from its checkpoint.
  void rewind() {
    cursor = 0;
    requested = false;
  }
  /// The result of the request (a lane's, or `scalar`: that of the robot's own sweep).
  void supply(const Result& r, bool scalar) {
    Entry& e = entries[size++];
    e.in = request;
    e.result = r;
    e.scalar = scalar;
    requested = false;
  }
};

/// Same interface as Sweep (ProblemType, State, Param, Result, problem(), try_evaluate,
/// evaluate, evaluate_cost, message()) over the robot's own Sweep. Without a cache attached it
/// is that sweep. With one, try_evaluate answers an input seen before (x0, t0, p, dt equal bit
/// for bit) from it, evaluates with the own sweep when the cache is full or its entry says so,
/// and otherwise records the request and returns SweepStatus::kDeferred. evaluate and
/// evaluate_cost always use the own sweep. Nothing allocates.
template <class Sweep, int kCapacity>
class ReplaySweep {
 public:
  using ProblemType = typename Sweep::ProblemType;
  using State = typename Sweep::State;
  using Param = typename Sweep::Param;
  using Result = typename Sweep::Result;
  using Cache = ReplayCache<Sweep, kCapacity>;

  template <class... Args>
  explicit ReplaySweep(Args&&... args) : sweep_(std::forward<Args>(args)...) {
    deferred_.status = SweepStatus::kDeferred;
    deferred_.grad_p.setZero();
  }

  ReplaySweep(const ReplaySweep&) = delete;
  ReplaySweep& operator=(const ReplaySweep&) = delete;

  const ProblemType& problem() const { return sweep_.problem(); }
  Sweep& scalar() { return sweep_; }
  /// nullptr: evaluate every input with the own sweep.
  void attach(Cache* cache) { cache_ = cache; }

  const Result& try_evaluate(const State& x0, double t0, const Param& p, double dt) {
    if (!cache_) return sweep_.try_evaluate(x0, t0, p, dt);
    Cache& c = *cache_;
    const int found = find(c, x0, t0, p, dt);
    if (found >= 0) {
      c.cursor = found + 1;
      const auto& e = c.entries[found];
      // Failures are rare: the own sweep gives the same status and flag, and the message.
      return e.scalar ? sweep_.try_evaluate(x0, t0, p, dt) : e.result;
    }
    if (c.size == kCapacity) return sweep_.try_evaluate(x0, t0, p, dt);
    c.request.x0 = x0;
    c.request.t0 = t0;
    c.request.p = p;
    c.request.dt = dt;
    c.requested = true;
    return deferred_;
  }

  const Result& evaluate(const State& x0, double t0, const Param& p, double dt) {
    return sweep_.evaluate(x0, t0, p, dt);
  }
  double evaluate_cost(const State& x0, double t0, const Param& p, double dt) {
    return sweep_.evaluate_cost(x0, t0, p, dt);
  }
  const char* message() const { return sweep_.message(); }

 private:
  template <class V>
  static bool same(const V& a, const V& b) {
    return a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) ==
               0;
  }
  static bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

  static bool matches(const typename Cache::Input& in, const State& x0, double t0, const Param& p,
                      double dt) {
    return same(in.dt, dt) && same(in.p, p) && same(in.t0, t0) && same(in.x0, x0);
  }

  // The entry of this input: a replayed call asks for its inputs in the order they were
  // supplied, so the one at the cursor first.
  static int find(const Cache& c, const State& x0, double t0, const Param& p, double dt) {
    if (c.cursor < c.size && matches(c.entries[c.cursor].in, x0, t0, p, dt)) return c.cursor;
    for (int i = 0; i < c.size; ++i) {
      if (matches(c.entries[i].in, x0, t0, p, dt)) return i;
    }
    return -1;
  }

  Sweep sweep_;
  Cache* cache_ = nullptr;
  Result deferred_;
};

}  // namespace nidmpc::detail
