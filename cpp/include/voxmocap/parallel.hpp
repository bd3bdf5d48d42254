// Thread-count control for the OpenMP kernels of the core.
#pragma once

namespace voxmocap {

// Number of threads the core's parallel regions use (default: OpenMP's default, usually
// the number of cores). n <= 0 restores the default.
void set_num_threads(int n);
int get_num_threads();

const char* version();

}  // namespace voxmocap
