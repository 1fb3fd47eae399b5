// nimbus_test.h -- assertions for shader unit tests, run by
// `nimbus test-shaders DIR` (see docs/shaders.md, "Shader tests").
//
// A test is a shader whose parameter list is NIMBUS_TEST_OUTPUTS and whose
// body makes checks:
//
//     #include "nimbus_test.h"
//     #include "nimbus_effects.h"
//     shader fire_test(NIMBUS_TEST_OUTPUTS)
//     {
//         CHECK(nimbus_fire_kelvin(1.0, 0.0, 0.0, 800.0, 2200.0) == 2200.0);
//         CHECK_CLOSE(nimbus_gain(0.5, 0.7), 0.5, 1e-6);
//     }
//
// The checks record into the test shader's output parameters, not into
// the log, so the runner reads the same results from the interpreter and
// the JIT and compares them, and the test stays valid OSL (under OSL's
// testshade, print the outputs with `-o nimbus_failures ...`).
//
// Contract with the runner (the output names are fixed):
//   nimbus_checks         checks evaluated
//   nimbus_failures       checks that failed (every failed evaluation)
//   nimbus_fail_line[k]   source line (__LINE__) of the k-th distinct failing check
//   nimbus_fail_kind[k]   1 CHECK, 2 CHECK_EQUAL, 3 CHECK_CLOSE, 4 CHECK_RANGE
//   nimbus_fail_count[k]  how many times that check failed
//   nimbus_fail_got[k]    its first failing value (as a colour; 0 for CHECK)
//   nimbus_fail_want[k]   what it was compared to (CHECK_RANGE: the bounds
//                         (lo, hi, 0) of the first failure's first component)
// At most NIMBUS_TEST_MAX_FAILS distinct failing lines are kept; the count
// of failures stays exact.
//
// Checks are statements and must be written in the test shader's body
// (the outputs are not visible inside user functions); a check inside a
// loop counts once per iteration. Values may be int, float or any triple.

#pragma once

#ifndef NIMBUS_TEST_H
#define NIMBUS_TEST_H

#define NIMBUS_TEST_MAX_FAILS 16

#define NIMBUS_TEST_OUTPUTS \
    output int nimbus_checks = 0, \
    output int nimbus_failures = 0, \
    output int nimbus_fail_line[NIMBUS_TEST_MAX_FAILS] = { 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0 }, \
    output int nimbus_fail_kind[NIMBUS_TEST_MAX_FAILS] = { 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0 }, \
    output int nimbus_fail_count[NIMBUS_TEST_MAX_FAILS] = { 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0 }, \
    output color nimbus_fail_got[NIMBUS_TEST_MAX_FAILS] = { color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0) }, \
    output color nimbus_fail_want[NIMBUS_TEST_MAX_FAILS] = { color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0), color(0) }

// |a - b| <= tol, componentwise for triples; NaN never passes.
int nimbus_test_close(float a, float b, float tol) { return fabs(a - b) <= tol; }
int nimbus_test_close(color a, color b, float tol)
{
    return nimbus_test_close(a[0], b[0], tol) && nimbus_test_close(a[1], b[1], tol)
        && nimbus_test_close(a[2], b[2], tol);
}
int nimbus_test_close(vector a, vector b, float tol)
{
    return nimbus_test_close(color(a[0], a[1], a[2]), color(b[0], b[1], b[2]), tol);
}
int nimbus_test_close(point a, point b, float tol) { return nimbus_test_close(vector(a), vector(b), tol); }
int nimbus_test_close(normal a, normal b, float tol) { return nimbus_test_close(vector(a), vector(b), tol); }

// lo <= x <= hi, componentwise for triples; NaN never passes.
int nimbus_test_in_range(float x, float lo, float hi) { return x >= lo && x <= hi; }
int nimbus_test_in_range(color x, float lo, float hi)
{
    return nimbus_test_in_range(x[0], lo, hi) && nimbus_test_in_range(x[1], lo, hi)
        && nimbus_test_in_range(x[2], lo, hi);
}
int nimbus_test_in_range(vector x, float lo, float hi)
{
    return nimbus_test_in_range(color(x[0], x[1], x[2]), lo, hi);
}
int nimbus_test_in_range(point x, float lo, float hi) { return nimbus_test_in_range(vector(x), lo, hi); }
int nimbus_test_in_range(normal x, float lo, float hi) { return nimbus_test_in_range(vector(x), lo, hi); }

// As a colour, for the failure record.
color nimbus_test_value(int x) { return color(float(x)); }
color nimbus_test_value(float x) { return color(x); }
color nimbus_test_value(color x) { return x; }
color nimbus_test_value(vector x) { return color(x[0], x[1], x[2]); }
color nimbus_test_value(point x) { return color(x[0], x[1], x[2]); }
color nimbus_test_value(normal x) { return color(x[0], x[1], x[2]); }

// Records one evaluated check at `line`; `ok` false records a failure.
#define NIMBUS_TEST_RECORD_(ok, kind, line, got, want) \
    do { \
        nimbus_checks += 1; \
        if (!(ok)) { \
            int nimbus_slot_ = -1; \
            int nimbus_used_ = min(nimbus_failures, NIMBUS_TEST_MAX_FAILS); \
            for (int nimbus_k_ = 0; nimbus_k_ < NIMBUS_TEST_MAX_FAILS; nimbus_k_++) \
                if (nimbus_slot_ < 0 && nimbus_k_ < nimbus_used_ && nimbus_fail_count[nimbus_k_] > 0 \
                    && nimbus_fail_line[nimbus_k_] == (line)) \
                    nimbus_slot_ = nimbus_k_; \
            if (nimbus_slot_ >= 0) { \
                nimbus_fail_count[nimbus_slot_] += 1; \
            } else { \
                for (int nimbus_k_ = 0; nimbus_k_ < NIMBUS_TEST_MAX_FAILS; nimbus_k_++) \
                    if (nimbus_slot_ < 0 && nimbus_fail_count[nimbus_k_] == 0) \
                        nimbus_slot_ = nimbus_k_; \
                if (nimbus_slot_ >= 0) { \
                    nimbus_fail_line[nimbus_slot_] = (line); \
                    nimbus_fail_kind[nimbus_slot_] = (kind); \
                    nimbus_fail_count[nimbus_slot_] = 1; \
                    nimbus_fail_got[nimbus_slot_] = (got); \
                    nimbus_fail_want[nimbus_slot_] = (want); \
                } \
            } \
            nimbus_failures += 1; \
        } \
    } while (0)

// CHECK(cond): cond is true (non-zero).
#define CHECK(cond) NIMBUS_TEST_RECORD_((cond), 1, __LINE__, color(0), color(0))

// CHECK_EQUAL(a, b): a == b exactly.
#define CHECK_EQUAL(a, b) \
    NIMBUS_TEST_RECORD_((a) == (b), 2, __LINE__, nimbus_test_value(a), nimbus_test_value(b))

// CHECK_CLOSE(a, b, tol): |a - b| <= tol (componentwise for triples).
#define CHECK_CLOSE(a, b, tol) \
    NIMBUS_TEST_RECORD_(nimbus_test_close((a), (b), (tol)), 3, __LINE__, nimbus_test_value(a), \
                        nimbus_test_value(b))

// CHECK_RANGE(x, lo, hi): lo <= x <= hi (componentwise for triples).
#define CHECK_RANGE(x, lo, hi) \
    NIMBUS_TEST_RECORD_(nimbus_test_in_range((x), (lo), (hi)), 4, __LINE__, nimbus_test_value(x), \
                        color((lo), (hi), 0.0))

#endif
