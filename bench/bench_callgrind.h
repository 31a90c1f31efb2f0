/* bench_callgrind.h - valgrind's callgrind client requests (collect one
 * solve, dump it) where valgrind's header is installed, else no-ops, so that
 * a counting benchmark also builds and runs outside valgrind. Bench code only. */
#ifndef SUBSFM_BENCH_CALLGRIND_H
#define SUBSFM_BENCH_CALLGRIND_H

#if defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#endif
#endif
#ifndef CALLGRIND_TOGGLE_COLLECT
#define CALLGRIND_TOGGLE_COLLECT
#define CALLGRIND_DUMP_STATS
#endif

#endif
