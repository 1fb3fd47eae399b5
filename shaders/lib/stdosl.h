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

#endif
