/*
 * GL_SPHERE_MAP texture coordinates, eye space, the way a graphics programmer
 * writes the loop for unit normals (the seed's loop does the same): the
 * normal is taken as given (no GL_NORMALIZE), the eye vector is normalised
 * by multiplying with a reciprocal, and so is the index.  One square root
 * and one division fewer per vertex than textbook.c, and wrong in
 * proportion when a normal is not of unit length.
 *
 * Built at bench time with  gcc -O3 -march=native -fopenmp -fno-math-errno
 * (see textbook.c for why the last flag).  No -ffast-math: the reciprocals
 * are IEEE divisions, so gcc keeps them as written.
 */
#include <math.h>
#include <omp.h>
#include <stddef.h>
#include <stdint.h>

#include "bench_timing.h"

/* One vertex: p, n are float3 (n of unit length), st is float2. */
static inline void sphere_map_vertex(const float *restrict p,
                                     const float *restrict n,
                                     float *restrict st)
{
    float inv_plen = 1.0f / sqrtf(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    float ux = p[0] * inv_plen, uy = p[1] * inv_plen, uz = p[2] * inv_plen;

    float d2 = 2.0f * (n[0] * ux + n[1] * uy + n[2] * uz);
    float rx = ux - d2 * n[0];
    float ry = uy - d2 * n[1];
    float rz = uz - d2 * n[2];

    float inv_m = 0.5f / sqrtf(rx * rx + ry * ry + (rz + 1.0f) * (rz + 1.0f));
    st[0] = rx * inv_m + 0.5f;
    st[1] = ry * inv_m + 0.5f;
}

/* Single-thread path: no OpenMP region at all, so the 1-thread figure is the
 * loop itself and not the loop plus fork/join. */
static void unit_normal_serial(const float *restrict pos, const float *restrict nrm,
                            float *restrict out, ptrdiff_t n)
{
    for (ptrdiff_t i = 0; i < n; i++)
        sphere_map_vertex(pos + 3 * i, nrm + 3 * i, out + 2 * i);
}

static void unit_normal_omp(const float *restrict pos, const float *restrict nrm,
                         float *restrict out, ptrdiff_t n, int threads)
{
    omp_set_num_threads(threads);
#pragma omp parallel for schedule(static)
    for (ptrdiff_t i = 0; i < n; i++)
        sphere_map_vertex(pos + 3 * i, nrm + 3 * i, out + 2 * i);
}

void kernel_run(const float *pos, const float *nrm, float *out, ptrdiff_t n,
                int threads)
{
    if (threads <= 1)
        unit_normal_serial(pos, nrm, out, n);
    else
        unit_normal_omp(pos, nrm, out, n, threads);
}

int64_t kernel_time_ns(const float *pos, const float *nrm, float *out,
                       ptrdiff_t n, int threads, int64_t calls)
{
    return bench_time_calls(kernel_run, pos, nrm, out, n, threads, calls);
}
