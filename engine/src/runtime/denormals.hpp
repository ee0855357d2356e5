// The floating-point environment of network work, shared by training and evaluation.
#pragma once

#include <xmmintrin.h>

namespace rle::engine {

// Denormal floats make Adam several times slower on these networks. Flushed only around network
// work: the environments' physics keeps IEEE semantics, as in Gymnasium.
class FlushDenormals {
 public:
  FlushDenormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | 0x8040); }  // FTZ | DAZ
  ~FlushDenormals() { _mm_setcsr(saved_); }
  FlushDenormals(const FlushDenormals&) = delete;
  FlushDenormals& operator=(const FlushDenormals&) = delete;

 private:
  unsigned saved_;
};

}  // namespace rle::engine
