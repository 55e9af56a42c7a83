// SPDX-License-Identifier: MIT
#pragma once

// NIDMPC_ALWAYS_INLINE marks the small functions of the sweeps' inner loops (a stage's dynamics,
// its adjoint, the reference, sin and cos). Compilers weigh a function's size against the growth
// of the whole translation unit: in a large one (a controller, a benchmark binary) GCC leaves
// them out of line, and every value live across each call is then saved and reloaded, on the
// chain of dependent operations from stage to stage. Eigen marks its kernels the same way.
// NIDMPC_COLD marks a rarely taken path kept out of line.
// A project may define either before including nidmpc (to nothing but `inline`, say).
#if defined(__GNUC__) || defined(__clang__)
#define NIDMPC_INLINE_ATTRIBUTES_ inline __attribute__((always_inline))
#define NIDMPC_COLD_ATTRIBUTES_ __attribute__((cold, noinline))
#elif defined(_MSC_VER)
#define NIDMPC_INLINE_ATTRIBUTES_ __forceinline
#define NIDMPC_COLD_ATTRIBUTES_ __declspec(noinline)
#else
#define NIDMPC_INLINE_ATTRIBUTES_ inline
#define NIDMPC_COLD_ATTRIBUTES_
#endif
#ifndef NIDMPC_ALWAYS_INLINE
#define NIDMPC_ALWAYS_INLINE NIDMPC_INLINE_ATTRIBUTES_
#endif
#ifndef NIDMPC_COLD
#define NIDMPC_COLD NIDMPC_COLD_ATTRIBUTES_
#endif

// NIDMPC_UNROLL_STAGES before a loop over the four stages of an RK4 step asks for it to be
// unrolled: GCC -O3 keeps a loop whose body holds the inline sin and cos and the forward-mode
// products, and unrolled, the stage constants fold and one stage's products overlap the next
// stage's chain.
#ifndef NIDMPC_UNROLL_STAGES
#if defined(__clang__)
#define NIDMPC_UNROLL_STAGES _Pragma("unroll 4")
#elif defined(__GNUC__)
#define NIDMPC_UNROLL_STAGES _Pragma("GCC unroll 4")
#else
#define NIDMPC_UNROLL_STAGES
#endif
#endif
