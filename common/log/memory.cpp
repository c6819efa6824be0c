#include "common/log/memory.hpp"

#include <malloc.h>

namespace stipple {

void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

}  // namespace stipple
