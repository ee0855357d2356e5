// LibTorch, then doctest: Debian's LibTorch logs through glog, whose CHECK, CHECK_EQ, ... macros
// would otherwise replace doctest's (a failing glog CHECK aborts the test binary instead of being
// reported). Include this instead of both in tests that use LibTorch.
#pragma once

#include <torch/torch.h>

#undef CHECK
#undef CHECK_EQ
#undef CHECK_NE
#undef CHECK_LE
#undef CHECK_LT
#undef CHECK_GE
#undef CHECK_GT

#include <doctest/doctest.h>
