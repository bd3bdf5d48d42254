// voxmocap_bench [filter]: runs every registered C++ benchmark whose name contains filter.
#include <cstdio>
#include <string>

#include "bench.hpp"
#include "voxmocap/parallel.hpp"

int main(int argc, char** argv) {
  const std::string filter = argc > 1 ? argv[1] : "";
  std::printf("voxmocap %s C++ benchmarks, %d threads\n", voxmocap::version(),
              voxmocap::get_num_threads());
  int ran = 0;
  for (const auto& e : voxmocap::bench::registry()) {
    if (!filter.empty() && e.name.find(filter) == std::string::npos) continue;
    e.run();
    ++ran;
  }
  if (ran == 0) std::printf("no benchmark matches '%s'\n", filter.c_str());
  return 0;
}
