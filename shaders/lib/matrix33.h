// matrix33.h -- a 3x3 matrix.
//
// Written for Nimbus to OSL's documented interface of this header: the
// struct (a `matrix` whose upper-left 3x3 block is the value, the rest of
// it the identity's), its arithmetic as operator functions (OSL's
// operator overloading), and the usual matrix functions. Not copied from
// OSL.

#pragma once

#ifndef MATRIX33_H
#define MATRIX33_H

struct matrix33 {
    matrix m;
};

// The 3x3 block of `m`, the rest set to the identity's.
matrix33 make_matrix33(matrix m) {
    return matrix33(matrix(m[0][0], m[0][1], m[0][2], 0,
                           m[1][0], m[1][1], m[1][2], 0,
                           m[2][0], m[2][1], m[2][2], 0,
                           0, 0, 0, 1));
}

matrix33 make_matrix33(float m00, float m01, float m02,
                       float m10, float m11, float m12,
                       float m20, float m21, float m22) {
    return matrix33(matrix(m00, m01, m02, 0, m10, m11, m12, 0, m20, m21, m22, 0, 0, 0, 0, 1));
}

matrix33 __operator__neg__(matrix33 a) { return make_matrix33(-a.m); }
matrix33 __operator__add__(matrix33 a, matrix33 b) { return make_matrix33(a.m + b.m); }
matrix33 __operator__add__(matrix33 a, float b) { return make_matrix33(a.m + matrix(b)); }
matrix33 __operator__add__(float a, matrix33 b) { return make_matrix33(matrix(a) + b.m); }
matrix33 __operator__sub__(matrix33 a, matrix33 b) { return make_matrix33(a.m - b.m); }
matrix33 __operator__sub__(matrix33 a, float b) { return make_matrix33(a.m - matrix(b)); }
matrix33 __operator__sub__(float a, matrix33 b) { return make_matrix33(matrix(a) - b.m); }
matrix33 __operator__mul__(matrix33 a, matrix33 b) { return make_matrix33(a.m * b.m); }
matrix33 __operator__mul__(matrix33 a, float b) { return make_matrix33(a.m * b); }
matrix33 __operator__mul__(float a, matrix33 b) { return make_matrix33(a * b.m); }
matrix33 __operator__div__(matrix33 a, matrix33 b) { return make_matrix33(a.m / b.m); }
matrix33 __operator__div__(matrix33 a, float b) { return make_matrix33(a.m / b); }
int __operator__eq__(matrix33 a, matrix33 b) { return a.m == b.m; }
int __operator__ne__(matrix33 a, matrix33 b) { return a.m != b.m; }

// A vector times the matrix (row vector, as `transform` with a matrix).
vector __operator__mul__(vector v, matrix33 a) { return transform(a.m, v); }

float determinant(matrix33 a) { return determinant(a.m); }
matrix33 transpose(matrix33 a) { return make_matrix33(transpose(a.m)); }

#endif
