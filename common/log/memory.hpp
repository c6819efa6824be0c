#pragma once
// Process-wide allocator settings shared by stipple's executables.
namespace stipple {

// Frames are large (tens of MB of per-pixel maps) and every capture allocates the same
// sizes again. glibc serves allocations above its mmap threshold (at most 32 MB) with
// fresh mappings and unmaps them on free, so each capture would pay the page faults of
// zeroing them again (a third of the pipeline's time in a VM). Keep them in the heap.
void keep_freed_memory();

}  // namespace stipple
