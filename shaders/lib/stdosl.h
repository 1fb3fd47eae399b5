// stdosl.h -- the standard include of Nimbus shaders, after OSL's own.
//
// OSL's stdosl.h also defines many standard library functions with
// bodies. Nimbus declares the whole standard library (math, noise, spline,
// color, closures, ...) as builtins in its one builtin table, so this
// header needs no function bodies; it keeps OSL's constants so shaders that
// `#include "stdosl.h"` and use them behave as under OSL.

#pragma once

#ifndef STDOSL_H
#define STDOSL_H

#define M_PI       3.1415926535897932        /* pi */
#define M_PI_2     1.5707963267948966        /* pi/2 */
#define M_PI_4     0.7853981633974483        /* pi/4 */
#define M_2_PI     0.6366197723675813        /* 2/pi */
#define M_2PI      6.2831853071795865        /* 2*pi */
#define M_4PI     12.566370614359173         /* 4*pi */
#define M_1_PI     0.3183098861837907        /* 1/pi */
#define M_2_SQRTPI 1.1283791670955126        /* 2/sqrt(pi) */
#define M_E        2.7182818284590452        /* e (Euler's number) */
#define M_LN2      0.6931471805599453        /* ln(2) */
#define M_LN10     2.3025850929940457        /* ln(10) */
#define M_LOG2E    1.4426950408889634        /* log_2(e) */
#define M_LOG10E   0.4342944819032518        /* log_10(e) */
#define M_SQRT2    1.4142135623730950        /* sqrt(2) */
#define M_SQRT1_2  0.7071067811865475        /* 1/sqrt(2) */

// The metadata OSL's stdosl.h marks its builtin declarations with, so
// headers written for OSL (Cycles' stdcycles.h declares its closures with
// `BUILTIN`) declare them the same way here. A declaration without a body
// binds to the Nimbus builtin of that signature, and one Nimbus lacks is an
// error only where it is called.
#define BUILTIN [[ int builtin = 1 ]]
#define BUILTIN_DERIV [[ int builtin = 1, int deriv = 1 ]]

// OSL's helpers for declaring a function for every triple type and float.
#define PERCOMP1(name)                          \
    normal name (normal x) BUILTIN;             \
    vector name (vector x) BUILTIN;             \
    point  name (point x) BUILTIN;              \
    color  name (color x) BUILTIN;              \
    float  name (float x) BUILTIN;

#define PERCOMP2(name)                          \
    normal name (normal x, normal y) BUILTIN;   \
    vector name (vector x, vector y) BUILTIN;   \
    point  name (point x, point y) BUILTIN;     \
    color  name (color x, color y) BUILTIN;     \
    float  name (float x, float y) BUILTIN;

#define PERCOMP2F(name)                         \
    normal name (normal x, float y) BUILTIN;    \
    vector name (vector x, float y) BUILTIN;    \
    point  name (point x, float y) BUILTIN;     \
    color  name (color x, float y) BUILTIN;     \
    float  name (float x, float y) BUILTIN;

// OSL's stdosl.h declares its math builtins this way; so does this one
// (each binds to Nimbus's own).
PERCOMP1 (sin)
PERCOMP1 (cos)
PERCOMP1 (tan)
PERCOMP1 (asin)
PERCOMP1 (acos)
PERCOMP1 (atan)
PERCOMP2 (atan2)
PERCOMP1 (sinh)
PERCOMP1 (cosh)
PERCOMP1 (tanh)
PERCOMP2F (pow)
PERCOMP1 (exp)
PERCOMP1 (exp2)
PERCOMP1 (expm1)
PERCOMP1 (log)
PERCOMP1 (log2)
PERCOMP1 (log10)
PERCOMP1 (logb)
PERCOMP1 (sqrt)
PERCOMP1 (inversesqrt)
PERCOMP1 (cbrt)
PERCOMP1 (abs)
PERCOMP1 (fabs)
PERCOMP1 (sign)
PERCOMP1 (floor)
PERCOMP1 (ceil)
PERCOMP1 (round)
PERCOMP1 (trunc)
PERCOMP2 (fmod)
PERCOMP2F (fmod)
PERCOMP2 (mod)
PERCOMP2F (mod)
PERCOMP2 (min)
PERCOMP2 (max)

#endif
