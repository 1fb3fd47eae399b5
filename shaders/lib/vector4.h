// vector4.h -- a 4D vector.
//
// Written for Nimbus to OSL's documented interface of this header: the
// struct, its arithmetic as operator functions (OSL's operator
// overloading), and component-wise math. Not copied from OSL.

#pragma once

#ifndef VECTOR4_H
#define VECTOR4_H

struct vector4 {
    float x;
    float y;
    float z;
    float w;
};

vector4 __operator__neg__(vector4 a) { return vector4(-a.x, -a.y, -a.z, -a.w); }

vector4 __operator__add__(vector4 a, vector4 b) { return vector4(a.x + b.x, a.y + b.y, a.z + b.z, a.w + b.w); }
vector4 __operator__add__(vector4 a, float b) { return vector4(a.x + b, a.y + b, a.z + b, a.w + b); }
vector4 __operator__add__(vector4 a, int b) { return a + (float) b; }
vector4 __operator__add__(float a, vector4 b) { return vector4(a + b.x, a + b.y, a + b.z, a + b.w); }
vector4 __operator__add__(int a, vector4 b) { return (float) a + b; }

vector4 __operator__sub__(vector4 a, vector4 b) { return vector4(a.x - b.x, a.y - b.y, a.z - b.z, a.w - b.w); }
vector4 __operator__sub__(vector4 a, float b) { return vector4(a.x - b, a.y - b, a.z - b, a.w - b); }
vector4 __operator__sub__(vector4 a, int b) { return a - (float) b; }
vector4 __operator__sub__(float a, vector4 b) { return vector4(a - b.x, a - b.y, a - b.z, a - b.w); }
vector4 __operator__sub__(int a, vector4 b) { return (float) a - b; }

vector4 __operator__mul__(vector4 a, vector4 b) { return vector4(a.x * b.x, a.y * b.y, a.z * b.z, a.w * b.w); }
vector4 __operator__mul__(vector4 a, float b) { return vector4(a.x * b, a.y * b, a.z * b, a.w * b); }
vector4 __operator__mul__(vector4 a, int b) { return a * (float) b; }
vector4 __operator__mul__(float a, vector4 b) { return vector4(a * b.x, a * b.y, a * b.z, a * b.w); }
vector4 __operator__mul__(int a, vector4 b) { return (float) a * b; }

vector4 __operator__div__(vector4 a, vector4 b) { return vector4(a.x / b.x, a.y / b.y, a.z / b.z, a.w / b.w); }
vector4 __operator__div__(vector4 a, float b) { return vector4(a.x / b, a.y / b, a.z / b, a.w / b); }
vector4 __operator__div__(vector4 a, int b) { return a / (float) b; }
vector4 __operator__div__(float a, vector4 b) { return vector4(a / b.x, a / b.y, a / b.z, a / b.w); }
vector4 __operator__div__(int a, vector4 b) { return (float) a / b; }

int __operator__eq__(vector4 a, vector4 b) { return a.x == b.x && a.y == b.y && a.z == b.z && a.w == b.w; }
int __operator__ne__(vector4 a, vector4 b) { return !(a == b); }

vector4 abs(vector4 a) { return vector4(abs(a.x), abs(a.y), abs(a.z), abs(a.w)); }
vector4 ceil(vector4 a) { return vector4(ceil(a.x), ceil(a.y), ceil(a.z), ceil(a.w)); }
vector4 floor(vector4 a) { return vector4(floor(a.x), floor(a.y), floor(a.z), floor(a.w)); }
vector4 sqrt(vector4 a) { return vector4(sqrt(a.x), sqrt(a.y), sqrt(a.z), sqrt(a.w)); }
vector4 exp(vector4 a) { return vector4(exp(a.x), exp(a.y), exp(a.z), exp(a.w)); }
vector4 log(vector4 a) { return vector4(log(a.x), log(a.y), log(a.z), log(a.w)); }
vector4 log2(vector4 a) { return vector4(log2(a.x), log2(a.y), log2(a.z), log2(a.w)); }
vector4 sin(vector4 a) { return vector4(sin(a.x), sin(a.y), sin(a.z), sin(a.w)); }
vector4 cos(vector4 a) { return vector4(cos(a.x), cos(a.y), cos(a.z), cos(a.w)); }
vector4 tan(vector4 a) { return vector4(tan(a.x), tan(a.y), tan(a.z), tan(a.w)); }
vector4 asin(vector4 a) { return vector4(asin(a.x), asin(a.y), asin(a.z), asin(a.w)); }
vector4 acos(vector4 a) { return vector4(acos(a.x), acos(a.y), acos(a.z), acos(a.w)); }
vector4 atan(vector4 a) { return vector4(atan(a.x), atan(a.y), atan(a.z), atan(a.w)); }
vector4 sign(vector4 a) { return vector4(sign(a.x), sign(a.y), sign(a.z), sign(a.w)); }

vector4 min(vector4 a, vector4 b) { return vector4(min(a.x, b.x), min(a.y, b.y), min(a.z, b.z), min(a.w, b.w)); }
vector4 min(vector4 a, float b) { return vector4(min(a.x, b), min(a.y, b), min(a.z, b), min(a.w, b)); }
vector4 max(vector4 a, vector4 b) { return vector4(max(a.x, b.x), max(a.y, b.y), max(a.z, b.z), max(a.w, b.w)); }
vector4 max(vector4 a, float b) { return vector4(max(a.x, b), max(a.y, b), max(a.z, b), max(a.w, b)); }
vector4 pow(vector4 a, vector4 b) { return vector4(pow(a.x, b.x), pow(a.y, b.y), pow(a.z, b.z), pow(a.w, b.w)); }
vector4 pow(vector4 a, float b) { return vector4(pow(a.x, b), pow(a.y, b), pow(a.z, b), pow(a.w, b)); }
vector4 fmod(vector4 a, vector4 b) { return vector4(fmod(a.x, b.x), fmod(a.y, b.y), fmod(a.z, b.z), fmod(a.w, b.w)); }
vector4 fmod(vector4 a, float b) { return vector4(fmod(a.x, b), fmod(a.y, b), fmod(a.z, b), fmod(a.w, b)); }
vector4 mod(vector4 a, vector4 b) { return vector4(mod(a.x, b.x), mod(a.y, b.y), mod(a.z, b.z), mod(a.w, b.w)); }
vector4 mod(vector4 a, float b) { return vector4(mod(a.x, b), mod(a.y, b), mod(a.z, b), mod(a.w, b)); }
vector4 atan2(vector4 a, vector4 b) { return vector4(atan2(a.x, b.x), atan2(a.y, b.y), atan2(a.z, b.z), atan2(a.w, b.w)); }
vector4 atan2(vector4 a, float b) { return vector4(atan2(a.x, b), atan2(a.y, b), atan2(a.z, b), atan2(a.w, b)); }
vector4 step(vector4 a, vector4 b) { return vector4(step(a.x, b.x), step(a.y, b.y), step(a.z, b.z), step(a.w, b.w)); }
vector4 step(vector4 a, float b) { return vector4(step(a.x, b), step(a.y, b), step(a.z, b), step(a.w, b)); }

vector4 clamp(vector4 x, vector4 lo, vector4 hi) { return max(min(x, hi), lo); }
vector4 clamp(vector4 x, float lo, float hi) { return max(min(x, hi), lo); }
vector4 mix(vector4 a, vector4 b, vector4 x) { return vector4(mix(a.x, b.x, x.x), mix(a.y, b.y, x.y), mix(a.z, b.z, x.z), mix(a.w, b.w, x.w)); }
vector4 mix(vector4 a, vector4 b, float x) { return vector4(mix(a.x, b.x, x), mix(a.y, b.y, x), mix(a.z, b.z, x), mix(a.w, b.w, x)); }
vector4 smoothstep(vector4 e0, vector4 e1, vector4 x) { return vector4(smoothstep(e0.x, e1.x, x.x), smoothstep(e0.y, e1.y, x.y), smoothstep(e0.z, e1.z, x.z), smoothstep(e0.w, e1.w, x.w)); }
vector4 smoothstep(float e0, float e1, vector4 x) { return vector4(smoothstep(e0, e1, x.x), smoothstep(e0, e1, x.y), smoothstep(e0, e1, x.z), smoothstep(e0, e1, x.w)); }

float dot(vector4 a, vector4 b) { return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w; }
float length(vector4 a) { return sqrt(dot(a, a)); }
float distance(vector4 a, vector4 b) { return length(a - b); }
vector4 normalize(vector4 a) {
    float l = length(a);
    return l < 1e-20 ? vector4(0, 0, 0, 0) : a / l;
}

#endif
