/*
 * Memory roofline for the sphere-map kernel: the same traffic per vertex
 * (reads two float3 = 24 bytes, writes one float2 = 8 bytes), the same loop
 * shape and threading as textbook.c, but only a couple of adds per vertex.
 * Every input float feeds an output, so the compiler has to load all of
 * them and cannot drop any part of the stream.
 *
 * No kernel that has to read and write these arrays can be much faster than
 * this loop (short of non-temporal stores, which neither side uses here).
 */
#include <omp.h>
#include <stddef.h>
#include <stdint.h>

#include "bench_timing.h"

static inline void stream_vertex(const float *restrict p,
                                 const float *restrict n,
                                 float *restrict st)
{
    st[0] = (p[0] + n[0]) + p[2];
    st[1] = (p[1] + n[1]) + n[2];
}

static void stream_serial(const float *restrict pos, const float *restrict nrm,
                          float *restrict out, ptrdiff_t n)
{
    for (ptrdiff_t i = 0; i < n; i++)
        stream_vertex(pos + 3 * i, nrm + 3 * i, out + 2 * i);
}

static void stream_omp(const float *restrict pos, const float *restrict nrm,
                       float *restrict out, ptrdiff_t n, int threads)
{
    omp_set_num_threads(threads);
#pragma omp parallel for schedule(static)
    for (ptrdiff_t i = 0; i < n; i++)
        stream_vertex(pos + 3 * i, nrm + 3 * i, out + 2 * i);
}

void kernel_run(const float *pos, const float *nrm, float *out, ptrdiff_t n,
                int threads)
{
    if (threads <= 1)
        stream_serial(pos, nrm, out, n);
    else
        stream_omp(pos, nrm, out, n, threads);
}

int64_t kernel_time_ns(const float *pos, const float *nrm, float *out,
                       ptrdiff_t n, int threads, int64_t calls)
{
    return bench_time_calls(kernel_run, pos, nrm, out, n, threads, calls);
}
