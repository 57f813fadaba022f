/*
 * In-C timing loop shared by the compiled contenders.
 *
 * For large arrays the benchmark wants the kernel's own throughput, so the
 * ctypes call overhead (~1 us) must stay out of the figure: Python calls
 * kernel_time_ns() once and the repetitions happen here.
 */
#ifndef SPHEREMAP_BENCH_TIMING_H
#define SPHEREMAP_BENCH_TIMING_H

#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef void (*bench_kernel_fn)(const float *pos, const float *nrm, float *out,
                                ptrdiff_t n, int threads);

static int64_t bench_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + (int64_t)ts.tv_nsec;
}

/* Total wall time of `calls` back-to-back kernel calls, in nanoseconds. */
static int64_t bench_time_calls(bench_kernel_fn kernel, const float *pos,
                                const float *nrm, float *out, ptrdiff_t n,
                                int threads, int64_t calls)
{
    int64_t start = bench_now_ns();
    for (int64_t c = 0; c < calls; c++) {
        kernel(pos, nrm, out, n, threads);
        /* Every call's stores must happen: an identical repeated call is a
         * candidate for elimination once the kernel is inlined here. */
        __asm__ volatile("" : : "r"(out) : "memory");
    }
    return bench_now_ns() - start;
}

#endif
