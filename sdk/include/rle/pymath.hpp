// Python's float arithmetic where it differs from what a C++ compiler emits, for bit-exact ports of
// Gymnasium's environments. Build such code with -ffp-contract=off and without -ffast-math.
#pragma once

namespace rle {

// Python's `x ** y` on floats: glibc's pow(). Defined out of line in librle_sdk so that the
// compiler cannot fold pow(x, 2.0) into x * x, which differs in the last bit for some inputs.
double py_pow(double x, double y);

}  // namespace rle
