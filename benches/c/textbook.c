/*
 * GL_SPHERE_MAP texture coordinates, eye space, written the way the formula
 * reads in the OpenGL spec: a plain loop over float arrays, no intrinsics.
 * This is the "what gcc gives you for free" baseline for spheremap's kernels.
 *
 * Built at bench time with  gcc -O3 -march=native -fopenmp -fno-math-errno.
 * -fno-math-errno is the one flag beyond the obvious ones, and it matters:
 * with errno semantics gcc guards each sqrtf with a branch to the libm call
 * (to set errno for negative inputs), the loop has control flow and is not
 * vectorised at all.  Results are unchanged: sqrtf is correctly rounded either
 * way.  Division stays IEEE division (no -ffast-math), so this is the
 * precise textbook loop, comparable with precision="exact".
 */
#include <math.h>
#include <omp.h>
#include <stddef.h>
#include <stdint.h>

#include "bench_timing.h"

/* One vertex: p, n are float3, st is float2.  static inline so both loops
 * below get it fused into their body and vectorised. */
static inline void sphere_map_vertex(const float *restrict p,
                                     const float *restrict n,
                                     float *restrict st)
{
    /* u: unit vector from the eye (origin) to the vertex. */
    float plen = sqrtf(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    float ux = p[0] / plen, uy = p[1] / plen, uz = p[2] / plen;

    /* GL_NORMALIZE: the normal is renormalised before use. */
    float nlen = sqrtf(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    float nx = n[0] / nlen, ny = n[1] / nlen, nz = n[2] / nlen;

    /* r: u reflected about n. */
    float d = nx * ux + ny * uy + nz * uz;
    float rx = ux - 2.0f * d * nx;
    float ry = uy - 2.0f * d * ny;
    float rz = uz - 2.0f * d * nz;

    float m = 2.0f * sqrtf(rx * rx + ry * ry + (rz + 1.0f) * (rz + 1.0f));
    st[0] = rx / m + 0.5f;
    st[1] = ry / m + 0.5f;
}

/* Single-thread path: no OpenMP region at all, so the 1-thread figure is the
 * loop itself and not the loop plus fork/join. */
static void textbook_serial(const float *restrict pos, const float *restrict nrm,
                            float *restrict out, ptrdiff_t n)
{
    for (ptrdiff_t i = 0; i < n; i++)
        sphere_map_vertex(pos + 3 * i, nrm + 3 * i, out + 2 * i);
}

static void textbook_omp(const float *restrict pos, const float *restrict nrm,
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
        textbook_serial(pos, nrm, out, n);
    else
        textbook_omp(pos, nrm, out, n, threads);
}

int64_t kernel_time_ns(const float *pos, const float *nrm, float *out,
                       ptrdiff_t n, int threads, int64_t calls)
{
    return bench_time_calls(kernel_run, pos, nrm, out, n, threads, calls);
}
