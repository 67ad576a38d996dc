// Process-wide runtime settings: thread count, device selection and the BLAS check.
#pragma once

#include <torch/types.h>

#include <string>
#include <utility>
#include <vector>

namespace srpose {

// Sets LibTorch's intra-op threads and OpenBLAS's threads; threads <= 0 means all cores.
void SetThreads(int threads);
int Threads();
// The threads of one of `processes` processes sharing this machine when the caller names
// none: all cores split evenly, at least one.
int DefaultThreads(int processes);

// OpenBLAS's own thread count (its pthread pool, separate from LibTorch's OpenMP pool);
// 0 when the BLAS in use is not OpenBLAS. SetBlasThreads returns the previous count and
// does nothing without OpenBLAS. The count is one process-wide setting: set it before work
// starts (SetThreads), never around work, or products other threads run meanwhile (a
// prefetching loader's detection, the estimator's lookahead) change split and last bits with
// the timing. Serial workers get single-threaded products from oneDNN instead
// (core/onednn.h: it threads with the calling thread's OpenMP count).
int BlasThreads();
int SetBlasThreads(int threads);

// Parses "cpu", "cuda" or "cuda:N"; refuses CUDA when this LibTorch was built without it.
torch::Device ParseDevice(const std::string& name);

// Path of the BLAS library LibTorch runs on: the object that defines the `sgemm_` LibTorch
// binds to, resolved through Debian's alternatives.
std::string BlasLibrary();
// Logs one warning per process when the BLAS is Debian's slow reference implementation.
void WarnIfReferenceBlas();

// Path of the library whose `malloc` this process runs on: gperftools' tcmalloc where the
// srpose executable (or a test binary) was linked with it (CMake's SRPOSE_TCMALLOC), else
// glibc's libc.
std::string MallocLibrary();

// Two idle-thread policies that suit a CPU shared by LibTorch's OpenMP pool and OpenBLAS's
// pthread pool: without them each pool's spinning workers steal the cores the other one
// needs (the train step ran 3x slower). With them, tcmalloc's report of each allocation over
// 1 GiB (a line on stderr) raised out of reach. All are read when the libraries load, so
// EnterProcessEnvironment (cpu_profile.h) sets any the user has not set and re-executes.
std::vector<std::pair<std::string, std::string>> LibraryEnvironment();
// Under glibc's malloc: keeps freed tensor buffers (up to 32 MiB, glibc's limit) in the heap
// instead of returning them to the kernel, so each step does not page-fault its activations
// in afresh. tcmalloc (MallocLibrary) keeps every size and ignores this.
void TuneAllocator();

}  // namespace srpose
