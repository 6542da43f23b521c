#pragma once

#include <cstdio>
#include <cstdlib>

// Our own bugs abort; bad input throws InputError (core/input_error.h) instead.
#define BEV_CHECK(cond)                                                          \
  do {                                                                           \
    if (!(cond)) {                                                               \
      std::fprintf(stderr, "%s:%d: BEV_CHECK failed: %s\n", __FILE__, __LINE__, \
                   #cond);                                                       \
      std::abort();                                                              \
    }                                                                            \
  } while (false)

#ifdef NDEBUG
#define BEV_DCHECK(cond) \
  do {                   \
  } while (false)
#else
#define BEV_DCHECK(cond) BEV_CHECK(cond)
#endif
