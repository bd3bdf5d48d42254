// Body model and iterated EKF: microseconds per call on one core, and heap allocations per
// filter update (counted by wrapping malloc in this executable).
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "bench.hpp"
#include "voxmocap/body_model.hpp"
#include "voxmocap/ekf.hpp"
#include "voxmocap/parallel.hpp"
#include "voxmocap/so3.hpp"

// Allocation counter: glibc exports __libc_malloc & co., so the executable can interpose malloc
// and still use the real allocator. Off under the sanitizers, which interpose malloc themselves.
#if !defined(__SANITIZE_ADDRESS__) && defined(__GLIBC__)
#define VOXMOCAP_COUNT_MALLOC 1
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* malloc(size_t n) {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  if (g_counting.load(std::memory_order_relaxed))
    g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
}
#endif

namespace {

using namespace voxmocap;
using namespace voxmocap::body;

struct Scene {
  Model model{mikic_skeleton(), default_dimensions(1750.0)};
  Eigen::VectorXd truth, start;
  RowMatrixX3d z;
  ArrayXb valid;
  Eigen::MatrixXd P0;

  Scene() {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const int na = model.n_axes();
    truth = Eigen::VectorXd::Zero(model.state_size());
    truth.head<3>() << 100.0, -200.0, 1000.0;
    truth.segment<3>(3) = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
    truth[6] = 0.8;
    for (int a = 0; a < na; ++a) {
      const double lo = model.lower()[a], hi = model.upper()[a];
      truth[7 + a] = lo + (0.2 + 0.6 * u(rng)) * (hi - lo);
    }
    start = truth;
    start.head<3>() += Eigen::Vector3d(60.0, -40.0, 30.0);
    start[6] += 0.2;
    for (int a = 0; a < na; ++a)
      start[7 + a] =
          std::clamp(truth[7 + a] + 0.35 * (u(rng) - 0.5), model.lower()[a], model.upper()[a]);
    Data d(model);
    forward_kinematics(model, d, truth);
    z = d.points;
    std::normal_distribution<double> n(0.0, 10.0);
    for (int i = 0; i < z.rows(); ++i)
      for (int c = 0; c < 3; ++c) z(i, c) += n(rng);
    valid = ArrayXb::Constant(model.n_points(), true);
    Eigen::VectorXd s(model.error_state_size());
    s.head<3>().setConstant(150.0);
    s.tail(model.error_state_size() - 3).setConstant(0.5);
    P0 = s.array().square().matrix().asDiagonal();
  }
};

PoseFilter make_filter(const Scene& s, int iterations) {
  FilterConfig c = default_filter_config(s.model);
  c.measurement_std.setConstant(10.0);
  c.max_iterations = iterations;
  c.tolerance_angle = 0.0;  // run exactly `iterations` iterations
  c.tolerance_translation = 0.0;
  return PoseFilter(s.model, c);
}

}  // namespace

VOXMOCAP_BENCH("body/kinematics") {
  set_num_threads(1);
  Scene s;
  Data d(s.model);
  RowMatrixXd J(3 * s.model.n_points(), s.model.state_size());
  RowMatrixXd Je(3 * s.model.n_points(), s.model.error_state_size());
  bench::report("body/forward kinematics, 23 points",
                bench::median_us([&] { forward_kinematics(s.model, d, s.truth); }, 20000));
  forward_kinematics(s.model, d, s.truth);
  bench::report("body/jacobian 69x23 (after FK)",
                bench::median_us([&] { jacobian_state(s.model, d, s.truth, J); }, 20000));
  bench::report("body/FK + jacobian 69x23", bench::median_us(
                                                [&] {
                                                  forward_kinematics(s.model, d, s.truth);
                                                  jacobian_state(s.model, d, s.truth, J);
                                                },
                                                20000));
  bench::report("body/error-state jacobian 69x22 (after FK)",
                bench::median_us([&] { jacobian_error_state(s.model, d, Je); }, 20000));
  set_num_threads(0);
}

VOXMOCAP_BENCH("body/filter") {
  set_num_threads(1);
  Scene s;
  for (int iterations : {1, 5}) {
    PoseFilter f = make_filter(s, iterations);
    const Eigen::VectorXd no_sigma(0);
    const double t_reset = bench::median_us([&] { f.reset(s.start, s.P0); }, 2000);
    const double t_both = bench::median_us(
        [&] {
          f.reset(s.start, s.P0);
          f.update(s.z, s.valid, no_sigma);
        },
        2000);
    char name[96];
    std::snprintf(name, sizeof name, "body/filter update, %d iteration%s (minus reset)", iterations,
                  iterations > 1 ? "s" : "");
    bench::report(name, t_both - t_reset);
  }
  set_num_threads(0);
}

// Heap allocations inside PoseFilter::update after construction (expected: 0). Also run by
// tests/test_pose_filter.py::test_update_does_not_allocate when the executable is built.
VOXMOCAP_BENCH("body/alloc") {
#ifdef VOXMOCAP_COUNT_MALLOC
  Scene s;
  {  // the counter itself must see an allocation (else a 0 below would prove nothing)
    g_allocations = 0;
    g_counting = true;
    Eigen::MatrixXd probe(50, 50);
    g_counting = false;
    std::printf("body/allocation counter self-check: %ld (expected >= 1)\n", g_allocations.load());
    if (probe.size() != 2500) std::printf("unexpected\n");
  }
  for (int iterations : {1, 5, 10}) {
    PoseFilter f = make_filter(s, iterations);
    const Eigen::VectorXd no_sigma(0), sigma = Eigen::VectorXd::Constant(s.model.n_points(), 12.0);
    ArrayXb some = s.valid;
    some.head(4).setConstant(false);
    f.reset(s.start, s.P0);
    f.predict();
    g_allocations = 0;
    g_counting = true;
    f.update(s.z, s.valid, no_sigma);
    f.predict();
    const UpdateResult& r = f.update(s.z, some, sigma);
    g_counting = false;
    std::printf("body/heap allocations in 2 updates of %2d iterations: %ld (last: %d iterations)\n",
                iterations, g_allocations.load(), r.iterations);
  }
#else
  std::printf("body/heap allocations: not counted in this build\n");
#endif
}
