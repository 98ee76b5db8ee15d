#include <malloc.h>

#include "controller/daemon.hpp"

int main(int argc, char** argv) {
  // A daemon that runs for weeks. glibc raises its mmap threshold to the size of
  // each large block freed, so frame batches, meshes and models soon come from the
  // heap, where a freed one can stay resident behind a small live block; and each
  // thread that allocates gets an arena of its own. A fixed threshold (which also
  // fixes the trim threshold) hands every block over 1 MiB back to the kernel when
  // it is freed, and four arenas bound what the worker threads can hold
  // (mallopt(3): M_MMAP_THRESHOLD, M_ARENA_MAX).
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
  mallopt(M_ARENA_MAX, 4);
  return thermocell::controller::run_daemon(argc, argv);
}
