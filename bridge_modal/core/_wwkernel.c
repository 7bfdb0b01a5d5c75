/*
 * Compiled kernel of counting.CountingSystem.evaluate: the Wittrick–Williams count J(ω) and the
 * pole-free characteristic function F(ω) of one layout at a batch of trial frequencies.
 *
 * It does exactly what the numpy path in counting.py does (same section functions, same
 * condensed vehicles, same block-tridiagonal storage), except that the blocks are eliminated
 * one after another along the deck (block L D L^T) instead of by cyclic reduction: both are
 * congruences, so the inertia is the same, and in C the sequential sweep is the cheaper one.
 * The numpy path stays as the reference; tests check that both agree.
 *
 * Plain C with pointer arguments, loaded through ctypes: no Python or numpy headers needed.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* The kernel is compiled twice from _wwkernel_body.h: in double (ww_evaluate) and in long
 * double, 80-bit on x86-64 (ww_evaluate_ld). A very short section (two wheels a few
 * millimetres apart, a wheel next to a support) has stiffness entries ~(L_span/L)^3 larger than
 * its neighbours and the Schur complements cancel that many digits; counting.py picks the long
 * double kernel for such layouts only, because it is about three times slower. */
#define SMALL_LAMBDA 1.5
#define N_TERMS 10
#define MAX_S 64


#define real double
#define FN(name) name
#define COS cos
#define SIN sin
#define EXP exp
#define COSH cosh
#define FLOOR floor
#define LOG log
#define FABS fabs
#define SQRT sqrt
#include "_wwkernel_body.h"
#undef real
#undef FN
#undef COS
#undef SIN
#undef EXP
#undef COSH
#undef FLOOR
#undef LOG
#undef FABS
#undef SQRT

#define real long double
#define FN(name) name##_ld
#define COS cosl
#define SIN sinl
#define EXP expl
#define COSH coshl
#define FLOOR floorl
#define LOG logl
#define FABS fabsl
#define SQRT sqrtl
#include "_wwkernel_body.h"
