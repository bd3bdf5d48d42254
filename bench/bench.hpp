// A tiny benchmark registry: each bench/bench_<area>.cpp registers functions with
// VOXMOCAP_BENCH(name) { ... }; voxmocap_bench [filter] runs those whose name contains filter.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

namespace voxmocap::bench {

struct Entry {
  std::string name;
  std::function<void()> run;
};

inline std::vector<Entry>& registry() {
  static std::vector<Entry> r;
  return r;
}

struct Register {
  Register(const char* name, std::function<void()> f) { registry().push_back({name, std::move(f)}); }
};

// Median wall time of `f` in microseconds over `reps` calls, after `warmup` calls.
template <typename F>
double median_us(F&& f, int reps = 200, int warmup = 10) {
  for (int i = 0; i < warmup; ++i) f();
  std::vector<double> t(static_cast<size_t>(reps));
  for (auto& ti : t) {
    auto a = std::chrono::steady_clock::now();
    f();
    auto b = std::chrono::steady_clock::now();
    ti = std::chrono::duration<double, std::micro>(b - a).count();
  }
  std::nth_element(t.begin(), t.begin() + reps / 2, t.end());
  return t[static_cast<size_t>(reps / 2)];
}

inline void report(const std::string& name, double us) { std::printf("%-48s %12.2f us\n", name.c_str(), us); }

}  // namespace voxmocap::bench

#define VOXMOCAP_BENCH_CAT2(a, b) a##b
#define VOXMOCAP_BENCH_CAT(a, b) VOXMOCAP_BENCH_CAT2(a, b)
#define VOXMOCAP_BENCH(name)                                                               \
  static void VOXMOCAP_BENCH_CAT(bench_fn_, __LINE__)();                                   \
  static ::voxmocap::bench::Register VOXMOCAP_BENCH_CAT(bench_reg_, __LINE__)(             \
      name, &VOXMOCAP_BENCH_CAT(bench_fn_, __LINE__));                                     \
  static void VOXMOCAP_BENCH_CAT(bench_fn_, __LINE__)()
