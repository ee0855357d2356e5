// Run-time failures and the FP environment of network work, shared by training and evaluation.
#pragma once

#include <xmmintrin.h>

#include <stdexcept>

namespace rle::engine {

// A run that cannot go on: a non-finite loss, a plugin breaking its contract mid-run.
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Denormal floats make Adam about 5x slower on these networks. Flushed only around network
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
