#include "rle/pymath.hpp"

#include <math.h>

namespace rle {

double py_pow(double x, double y) {
  double (*volatile glibc_pow)(double, double) = ::pow;  // volatile: keep the libm call
  return glibc_pow(x, y);
}

}  // namespace rle
