#pragma once
// STIPPLE_AVX2_CLONE before a hot, vectorisable loop's function: GCC builds it twice,
// for AVX2 (four doubles a lane instead of two) and for the baseline, and the loader
// picks one by the CPU, so the build stays portable. The same values either way:
// the "avx2" target brings no FMA, so no multiply-adds are contracted.
// Not under ThreadSanitizer: its runtime is not up yet when the loader runs the
// clone's resolver (the tsan test executables crashed at start).
#if defined(__SANITIZE_THREAD__)
#define STIPPLE_AVX2_CLONE
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define STIPPLE_AVX2_CLONE
#endif
#endif
#ifndef STIPPLE_AVX2_CLONE
#define STIPPLE_AVX2_CLONE __attribute__((target_clones("avx2", "default")))
#endif

// Before a helper of a cloned function (a template its loops live in): inlined, it is
// built for the clone's target; called out of line, it would run the baseline's code
// in both clones (GCC does not clone callees).
#define STIPPLE_CLONE_INLINE __attribute__((always_inline)) inline
// The same for a lambda such a helper calls (after its parameter list).
#define STIPPLE_LAMBDA_INLINE __attribute__((always_inline))
