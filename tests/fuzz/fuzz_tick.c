/*
 * libFuzzer harness of the IFPC runtime: ifpc_init, ifpc_reset and a sequence of ifpc_tick calls, decoded from the
 * fuzzer's bytes, against one generated folder (one binary per folder):
 *
 *   clang -std=c99 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer \
 *       -DIFPC_PREFIX=talos_rf -DIFPC_PREFIX_UC=TALOS_RF -I generated/talos_rf/include -I runtime/c \
 *       tests/fuzz/fuzz_tick.c runtime/c/ifpc.c runtime/c/ifpc_linalg.c generated/talos_rf/src/talos_rf_terms.c \
 *       -lm -o fuzz_talos_rf
 *   ./fuzz_talos_rf -max_total_time=60 corpus_copy/        (tests/fuzz/README.md; tests/fuzz/test_fuzz_tick.py)
 *
 * Invariants (abort() with a line "ifpc-fuzz: invariant violated: ..." on stderr, so libFuzzer reports a crash):
 *   I1  every status is a documented code: ifpc_init's in {OK, BAD_ARG, BAD_MODEL}, ifpc_reset's and ifpc_tick's an
 *       ifpc_status_t value, and ifpc_tick returns out.status;
 *   I2  status >= 0: every real field of ifpc_out_t is finite (IFPC_OUT_FIELDS);
 *   I3  status < 0: the controller's memory (the first IFPC_STATE_MEMORY_BYTES of ifpc_state_t, before its
 *       scratch) is byte-for-byte the one before the call (memcpy / memcmp);
 *   I4  status < 0 on a ready controller: out holds the last valid references (theta_ref, dtheta_ref, ddtheta_ref,
 *       tau of the memory), a NULL argument other than st included; a controller that is not ready answers
 *       IFPC_NOT_READY (unless an argument is NULL: IFPC_BAD_ARG);
 *   I5  status >= 0: the measured inputs were finite and theta within [THETA_MIN - limit_tol, THETA_MAX + limit_tol],
 *       the phase valid, flags only IFPC_FLAG_* bits, IFPC_FLAG_SUPPORT_DAMPED set exactly when the status is
 *       IFPC_DAMPED, IFPC_FLAG_PHASE_SWITCH exactly when the phase changed, one more tick counted;
 *   and no AddressSanitizer / UndefinedBehaviorSanitizer report (-fno-sanitize-recover=all makes UB abort).
 * -DFUZZ_SELFTEST=1..5 breaks one check on purpose (1 I1, 2 I2, 3 I3, 4 UBSan, 5 ASan): the pytest driver asserts
 * that libFuzzer then reports a crash, so no check can silently pass.
 * With IFPC_FUZZ_TRACE set in the environment every call's status is printed to stderr (the seed tests read it).
 *
 * Input format (tests/fuzz/make_seeds.py writes it). Every read past the end yields 0 bytes, and 0 bytes mean
 * "keep the default": any prefix of an input is an input, and the empty input is one held tick.
 *   header   u8 h: bits 0-2 ticks - 1 (1..8); bits 3-4 second foot (0 none, 1 the model's foot extremity, 2 u8 % NE,
 *            3 a raw i8); bits 5-6 dt (0.005, 0.001, 0.02, or an element, base 0.005 in [1e-4, 0.05]); bit 7 reset
 *            from a decoded state (fields theta, base the posture in the limits, and dtheta, base 0 in [-2, 2])
 *            instead of the posture at rest; then [u8 foot if mode 2 or 3] [element dt if mode 3] [theta dtheta].
 *   tick     u8 t: bits 0-1 base pose (0 NULL, 1 the kinematic pose at theta, 2-3 a pose, base the kinematic one);
 *            bit 2 ifpc_reset(theta, dtheta) just before the tick; bit 3 one NULL argument instead, bits 4-6 % 6 which
 *            (st, g, theta, dtheta, ref, out: IFPC_BAD_ARG, nothing changed); then field theta (base: the previous
 *            tick's out.theta_ref if it succeeded, else its theta; range the joint limits), field dtheta (base
 *            likewise; [-5, 5]), [pose], every field of ifpc_ref_t in IFPC_REF_FIELDS order (base: ifpc_ref_hold of the
 *            controller; ranges about the base, the posture in the limits) and every field of ifpc_gains_t in
 *            IFPC_GAINS_FIELDS order (base: the previous tick's gains, at first ifpc_gains_default; range
 *            [0, max(4 |base|, 1)], rcond < 0.5, limit_tol < 0.05, bands < half the joint's range).
 *   field    of reals: u8 m, m % 6: 0 base; 1 each element by the element code; 2 each base + i8/127 * 5 % of the
 *            range; 3 u8 index (% count), that element by the element code, the others base; 4 each
 *            lo + (hi - lo) u8 / 255; 5 one element code for all elements.
 *            A field named *pose* with 16 columns is a matrix of 4 x 4 poses, one pose code per row.
 *            Of ints: per element u8 m, m % 6: 0 base, 1 0, 2 1, 3 toggle (base == 0), 4 an i8, 5 a raw i32.
 *   element  u8 m, m % 8: 0 base; 1 lo + (hi - lo) u16 / 65535; 2 base + i8/127 * 1 % of the range; 3 a raw real
 *            (sizeof(ifpc_real) bytes: any NaN, Inf, huge, denormal); 4 special[u8 % 32] (0, -0, +-1, NaN, +-Inf,
 *            +-DBL_MAX, +-DBL_MIN, denormal, +-1e300, 1e-300, +-1e30, +-1e9, lo, hi, just beyond lo - 1e-3 and
 *            hi + 1e-3, base, -base, ...); 5 base 2^(i8/4); 6 u8 b: beyond lo (b even) or hi (b odd) by
 *            (b >> 1)/127 * 1 % of the range (0: exactly lo or hi); 7 a raw float32 (4 bytes).
 *   pose     u8 m, m % 6: 0 base; 1 base * (small rigid motion: rotation vector i8/127 * 0.1 rad, translation
 *            i8/127 * 0.05 m, 6 bytes); 2 a rigid transform (rotation vector i16/32767 * pi, translation i16/32767 m,
 *            12 bytes); 3 base with element u8 % 16 plus i8 2^-24 (straddles the 1e-6 rigidity tolerance);
 *            4 the 16 elements as a field of reals (base +- 1: almost never rigid); 5 base * a rotation by
 *            pi - u8 1e-3 about the axis of 3 i8 (the logarithm near pi).
 * Integers are little-endian; i8 / i16 are two's complement.
 */
#include "ifpc.h"
#include "ifpc_linalg.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NJ IFPC_NJ
#define NT IFPC_NT
#define NE IFPC_NE
#define NE1 IFPC_NE1
#define FUZZ_PI 3.14159265358979323846

#ifndef FUZZ_SELFTEST
#define FUZZ_SELFTEST 0
#endif
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* Element kind of a field, from its X-macro type token. */
#define KIND_ifpc_real 0
#define KIND_int 1
#define KIND_unsigned 2

static const double theta_lo[NJ] = IFPC_M(_THETA_MIN);
static const double theta_hi[NJ] = IFPC_M(_THETA_MAX);
static const double posture0[NJ] = IFPC_M(_POSTURE);
#if NE > 0
static const char *const ext_names[NE] = IFPC_M(_EXT_NAMES);
#endif

/* -- byte reader ------------------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    size_t n;
} rd_t;

static unsigned rd_u8(rd_t *r)
{
    if (!r->n)
        return 0;
    --r->n;
    return *r->p++;
}

static int rd_i8(rd_t *r)
{
    unsigned b = rd_u8(r);
    return b < 128 ? (int)b : (int)b - 256;
}

static unsigned rd_u16(rd_t *r)
{
    unsigned lo = rd_u8(r);
    return lo | rd_u8(r) << 8;
}

static int rd_i16(rd_t *r)
{
    unsigned u = rd_u16(r);
    return u < 32768 ? (int)u : (int)u - 65536;
}

static void rd_bytes(rd_t *r, void *dst, size_t n)
{
    unsigned char *d = (unsigned char *)dst;
    size_t i;
    for (i = 0; i < n; ++i)
        d[i] = (unsigned char)rd_u8(r);
}

/* A double into ifpc_real (in a float build, out-of-range values become +-Inf instead of an undefined conversion). */
static ifpc_real to_real(double v)
{
#if IFPC_FLOAT
    if (v > FLT_MAX)
        return (ifpc_real)INFINITY;
    if (v < -FLT_MAX)
        return (ifpc_real)-INFINITY;
#endif
    return (ifpc_real)v;
}

/* -- element, field and pose codes ---------------------------------------------------- */

static double special(unsigned k, double base, double lo, double hi)
{
    switch (k % 32) {
    case 0: return 0.0;
    case 1: return -0.0;
    case 2: return 1.0;
    case 3: return -1.0;
    case 4: return NAN;
    case 5: return -NAN;
    case 6: return INFINITY;
    case 7: return -INFINITY;
    case 8: return DBL_MAX;
    case 9: return -DBL_MAX;
    case 10: return DBL_MIN;
    case 11: return -DBL_MIN;
    case 12: return 4.9406564584124654e-324; /* smallest denormal */
    case 13: return 1e300;
    case 14: return -1e300;
    case 15: return 1e-300;
    case 16: return 1e30;
    case 17: return -1e30;
    case 18: return 1e9;
    case 19: return -1e9;
    case 20: return lo;
    case 21: return hi;
    case 22: return nextafter(lo - 1e-3, -INFINITY); /* just beyond the default limit tolerance */
    case 23: return nextafter(hi + 1e-3, INFINITY);
    case 24: return lo - 1e-3;
    case 25: return hi + 1e-3;
    case 26: return base;
    case 27: return -base;
    case 28: return FLT_MAX;
    case 29: return 1e-12;
    case 30: return 0.5;
    default: return 2.0;
    }
}

static double dec_elem(rd_t *r, double base, double lo, double hi)
{
    double w = hi - lo;
    switch (rd_u8(r) % 8) {
    case 0: return base;
    case 1: return lo + w * (double)rd_u16(r) / 65535.0;
    case 2: return base + w * (double)rd_i8(r) / 127.0 * 0.01;
    case 3: {
        ifpc_real v;
        rd_bytes(r, &v, sizeof v);
        return (double)v;
    }
    case 4: return special(rd_u8(r), base, lo, hi);
    case 5: return base * ldexp(1.0, rd_i8(r) / 4);
    case 6: {
        unsigned b = rd_u8(r);
        double d = w * (double)(b >> 1) / 127.0 * 0.01;
        return (b & 1) ? hi + d : lo - d;
    }
    default: {
        float f;
        rd_bytes(r, &f, sizeof f);
        return (double)f;
    }
    }
}

static void dec_reals(rd_t *r, int n, ifpc_real *x, const ifpc_real *base, const ifpc_real *lo, const ifpc_real *hi)
{
    int i;
    unsigned m = rd_u8(r) % 6;
    for (i = 0; i < n; ++i)
        x[i] = base[i];
    switch (m) {
    case 0: break;
    case 1:
        for (i = 0; i < n; ++i)
            x[i] = to_real(dec_elem(r, (double)base[i], (double)lo[i], (double)hi[i]));
        break;
    case 2:
        for (i = 0; i < n; ++i)
            x[i] = to_real((double)base[i] + ((double)hi[i] - (double)lo[i]) * (double)rd_i8(r) / 127.0 * 0.05);
        break;
    case 3:
        i = (int)(rd_u8(r) % (unsigned)n);
        x[i] = to_real(dec_elem(r, (double)base[i], (double)lo[i], (double)hi[i]));
        break;
    case 4:
        for (i = 0; i < n; ++i)
            x[i] = to_real((double)lo[i] + ((double)hi[i] - (double)lo[i]) * (double)rd_u8(r) / 255.0);
        break;
    default: {
        ifpc_real v = to_real(dec_elem(r, (double)base[0], (double)lo[0], (double)hi[0]));
        for (i = 0; i < n; ++i)
            x[i] = v;
    }
    }
}

/* R = exp([w]x) (Rodrigues), row-major 3 x 3. */
static void rot_exp(const double *w, double *rm)
{
    double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), k[3] = {0.0, 0.0, 0.0}, c, s, v;
    int i, j;
    if (th > 0.0)
        for (i = 0; i < 3; ++i)
            k[i] = w[i] / th;
    c = cos(th);
    s = sin(th);
    v = 1.0 - c;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j)
            rm[i * 3 + j] = v * k[i] * k[j] + (i == j ? c : 0.0);
    rm[1] -= s * k[2];
    rm[2] += s * k[1];
    rm[3] += s * k[2];
    rm[5] -= s * k[0];
    rm[6] -= s * k[1];
    rm[7] += s * k[0];
}

/* x = base * (R, p) for 4 x 4 row-major poses. */
static void pose_apply(const ifpc_real *base, const double *rm, const double *p, ifpc_real *x)
{
    double t[16] = {0}, c[16];
    int i, j, k;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 3; ++j)
            t[i * 4 + j] = rm[i * 3 + j];
        t[i * 4 + 3] = p[i];
    }
    t[15] = 1.0;
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j) {
            double s = 0.0;
            for (k = 0; k < 4; ++k)
                s += (double)base[i * 4 + k] * t[k * 4 + j];
            c[i * 4 + j] = s;
        }
    for (i = 0; i < 16; ++i)
        x[i] = to_real(c[i]);
}

static void dec_pose(rd_t *r, ifpc_real *x, const ifpc_real *base)
{
    static const ifpc_real eye[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    double w[3], p[3] = {0.0, 0.0, 0.0}, rm[9];
    ifpc_real lo[16], hi[16];
    int i;
    switch (rd_u8(r) % 6) {
    case 0:
        memcpy(x, base, 16 * sizeof *x);
        break;
    case 1:
        for (i = 0; i < 3; ++i)
            w[i] = (double)rd_i8(r) / 127.0 * 0.1;
        for (i = 0; i < 3; ++i)
            p[i] = (double)rd_i8(r) / 127.0 * 0.05;
        rot_exp(w, rm);
        pose_apply(base, rm, p, x);
        break;
    case 2:
        for (i = 0; i < 3; ++i)
            w[i] = (double)rd_i16(r) / 32767.0 * FUZZ_PI;
        for (i = 0; i < 3; ++i)
            p[i] = (double)rd_i16(r) / 32767.0;
        rot_exp(w, rm);
        pose_apply(eye, rm, p, x);
        break;
    case 3:
        memcpy(x, base, 16 * sizeof *x);
        i = (int)(rd_u8(r) % 16);
        x[i] = to_real((double)x[i] + ldexp((double)rd_i8(r), -24));
        break;
    case 4:
        for (i = 0; i < 16; ++i) {
            lo[i] = to_real((double)base[i] - 1.0);
            hi[i] = to_real((double)base[i] + 1.0);
        }
        dec_reals(r, 16, x, base, lo, hi);
        break;
    default: {
        double n = 0.0, ang;
        for (i = 0; i < 3; ++i) {
            w[i] = (double)rd_i8(r);
            n += w[i] * w[i];
        }
        ang = FUZZ_PI - 1e-3 * (double)rd_u8(r);
        if (n == 0.0) {
            w[2] = 1.0;
            n = 1.0;
        }
        n = sqrt(n);
        for (i = 0; i < 3; ++i)
            w[i] *= ang / n;
        rot_exp(w, rm);
        pose_apply(base, rm, p, x);
    }
    }
}

static int dec_int(rd_t *r, int base)
{
    switch (rd_u8(r) % 6) {
    case 0: return base;
    case 1: return 0;
    case 2: return 1;
    case 3: return base == 0;
    case 4: return rd_i8(r);
    default: {
        int32_t v;
        rd_bytes(r, &v, sizeof v);
        return (int)v;
    }
    }
}

/* One field of a public struct from the bytes: nr x nc elements of the given kind. */
static void dec_field(rd_t *r, int kind, const char *name, int nr, int nc, void *x, const void *base, const void *lo,
                      const void *hi)
{
    int i, n = nr * nc;
    if (kind == KIND_ifpc_real) {
        if (nc == 16 && strstr(name, "pose"))
            for (i = 0; i < nr; ++i)
                dec_pose(r, (ifpc_real *)x + 16 * i, (const ifpc_real *)base + 16 * i);
        else
            dec_reals(r, n, (ifpc_real *)x, (const ifpc_real *)base, (const ifpc_real *)lo, (const ifpc_real *)hi);
    } else if (kind == KIND_int) {
        for (i = 0; i < n; ++i)
            ((int *)x)[i] = dec_int(r, ((const int *)base)[i]);
    } else {
        for (i = 0; i < n; ++i) {
            int v = dec_int(r, (int)(((const unsigned *)base)[i] & INT_MAX));
            ((unsigned *)x)[i] = (unsigned)v;
        }
    }
}

/* Every field of a struct through its X-macro list: x from the bytes, about base, in [lo, hi]. */
#define DEC_FIELD(type, name, nr, nc) dec_field(r, KIND_##type, #name, nr, nc, &x->name, &base->name, &lo->name, &hi->name);
#define DEC_SCALAR(type, name) DEC_FIELD(type, name, 1, 1)
#define DEC_VECTOR(type, name, n) DEC_FIELD(type, name, 1, n)
#define DEC_MATRIX(type, name, nr, nc) DEC_FIELD(type, name, nr, nc)

static void dec_gains(rd_t *r, ifpc_gains_t *x, const ifpc_gains_t *base, const ifpc_gains_t *lo, const ifpc_gains_t *hi)
{
    IFPC_GAINS_FIELDS(DEC_SCALAR, DEC_VECTOR, DEC_MATRIX)
}

static void dec_ref(rd_t *r, ifpc_ref_t *x, const ifpc_ref_t *base, const ifpc_ref_t *lo, const ifpc_ref_t *hi)
{
    IFPC_REF_FIELDS(DEC_SCALAR, DEC_VECTOR, DEC_MATRIX)
}

/* -- plausible ranges ------------------------------------------------------------------ */

/* Real elements of a field set to v (other kinds untouched). */
static void set_reals(int kind, int n, void *x, double v)
{
    int i;
    if (kind == KIND_ifpc_real)
        for (i = 0; i < n; ++i)
            ((ifpc_real *)x)[i] = to_real(v);
}

/* Gains: [0, max(4 |default|, 1)]. */
static void gain_range(int kind, int n, const void *def, void *lo, void *hi)
{
    int i;
    if (kind != KIND_ifpc_real)
        return;
    for (i = 0; i < n; ++i) {
        double d = fabs((double)((const ifpc_real *)def)[i]);
        ((ifpc_real *)lo)[i] = 0;
        ((ifpc_real *)hi)[i] = to_real(4.0 * d > 1.0 ? 4.0 * d : 1.0);
    }
}

/* References: base +- span. */
static void ref_range(int kind, int n, const void *base, const void *span, void *lo, void *hi)
{
    int i;
    if (kind != KIND_ifpc_real)
        return;
    for (i = 0; i < n; ++i) {
        double b = (double)((const ifpc_real *)base)[i], s = (double)((const ifpc_real *)span)[i];
        ((ifpc_real *)lo)[i] = to_real(b - s);
        ((ifpc_real *)hi)[i] = to_real(b + s);
    }
}

#define SPAN_FIELD(type, name, nr, nc) set_reals(KIND_##type, (nr) * (nc), &x->name, 1.0);
#define SPAN_SCALAR(type, name) SPAN_FIELD(type, name, 1, 1)
#define SPAN_VECTOR(type, name, n) SPAN_FIELD(type, name, 1, n)
#define SPAN_MATRIX(type, name, nr, nc) SPAN_FIELD(type, name, nr, nc)
#define GRANGE_FIELD(type, name, nr, nc) gain_range(KIND_##type, (nr) * (nc), &def->name, &lo->name, &hi->name);
#define GRANGE_SCALAR(type, name) GRANGE_FIELD(type, name, 1, 1)
#define GRANGE_VECTOR(type, name, n) GRANGE_FIELD(type, name, 1, n)
#define GRANGE_MATRIX(type, name, nr, nc) GRANGE_FIELD(type, name, nr, nc)
#define RRANGE_FIELD(type, name, nr, nc) ref_range(KIND_##type, (nr) * (nc), &base->name, &span->name, &lo->name, &hi->name);
#define RRANGE_SCALAR(type, name) RRANGE_FIELD(type, name, 1, 1)
#define RRANGE_VECTOR(type, name, n) RRANGE_FIELD(type, name, 1, n)
#define RRANGE_MATRIX(type, name, nr, nc) RRANGE_FIELD(type, name, nr, nc)

static ifpc_gains_t g_def, g_lo, g_hi;
static ifpc_ref_t r_span;
static int model_foot = -1, trace;

static void gains_ranges(const ifpc_gains_t *def, ifpc_gains_t *lo, ifpc_gains_t *hi)
{
    int j;
    IFPC_GAINS_FIELDS(GRANGE_SCALAR, GRANGE_VECTOR, GRANGE_MATRIX)
    hi->rcond_support = hi->rcond_ext = to_real(0.5);
    hi->limit_tol = to_real(0.05);
    for (j = 0; j < NJ; ++j)
        hi->limit_band[j] = to_real(0.5 * (theta_hi[j] - theta_lo[j]));
}

static void ref_spans(ifpc_ref_t *x)
{
    int r;
    IFPC_REF_FIELDS(SPAN_SCALAR, SPAN_VECTOR, SPAN_MATRIX)
    for (r = 0; r < NT; ++r) {
        x->Q[r] = to_real(5.0 * IFPC_MASS);   /* N: m_T times 5 m/s^2 */
        x->iQ[r] = to_real(IFPC_MASS);        /* N s: m_T times 1 m/s */
        x->iiQ[r] = to_real(0.1 * IFPC_MASS); /* kg m: the com 10 cm away */
    }
#if NE > 0
    for (r = 0; r < NE; ++r) {
        int k;
        for (k = 0; k < NT; ++k)
            x->ext_acc[r][k] = to_real(10.0);
    }
#endif
}

static void ref_ranges(const ifpc_ref_t *base, const ifpc_ref_t *span, ifpc_ref_t *lo, ifpc_ref_t *hi)
{
    int j;
    IFPC_REF_FIELDS(RRANGE_SCALAR, RRANGE_VECTOR, RRANGE_MATRIX)
    for (j = 0; j < NJ; ++j) {
        lo->posture[j] = to_real(theta_lo[j]);
        hi->posture[j] = to_real(theta_hi[j]);
    }
}

static void setup_once(void)
{
    static int done;
    if (done)
        return;
    done = 1;
    trace = getenv("IFPC_FUZZ_TRACE") != NULL;
    ifpc_gains_default(&g_def);
    gains_ranges(&g_def, &g_lo, &g_hi);
    ref_spans(&r_span);
#if NE > 0
    {
        int e;
        for (e = 0; e < NE; ++e)
            if (strstr(ext_names[e], "foot"))
                model_foot = e;
    }
#endif
}

/* -- invariants ------------------------------------------------------------------------- */

static int cur_tick;

static void violated(const char *what, int status)
{
    fprintf(stderr, "ifpc-fuzz: invariant violated: %s (tick %d, status %d: %s)\n", what, cur_tick, status,
            ifpc_status_str(status));
    abort();
}

/* I1: a value of ifpc_status_t. */
static int documented(int s)
{
    switch (s) {
    case IFPC_OK:
    case IFPC_DAMPED:
    case IFPC_BAD_INPUT:
    case IFPC_OUT_OF_LIMITS:
    case IFPC_BAD_ARG:
    case IFPC_NOT_READY:
    case IFPC_NUMERIC:
    case IFPC_BAD_MODEL:
        return 1;
    default:
        return 0;
    }
}

static const char *bad_field;
static int bad_index;

/* I2: the first non-finite real of a field is recorded in bad_field / bad_index. */
static void check_finite(int kind, int n, const void *x, const char *name)
{
    int i;
    if (kind != KIND_ifpc_real || bad_field)
        return;
    for (i = 0; i < n; ++i)
        if (!isfinite((double)((const ifpc_real *)x)[i])) {
            bad_field = name;
            bad_index = i;
            return;
        }
}

#define FIN_FIELD(type, name, nr, nc) check_finite(KIND_##type, (nr) * (nc), &o->name, #name);
#define FIN_SCALAR(type, name) FIN_FIELD(type, name, 1, 1)
#define FIN_VECTOR(type, name, n) FIN_FIELD(type, name, 1, n)
#define FIN_MATRIX(type, name, nr, nc) FIN_FIELD(type, name, nr, nc)

static void out_finite(const ifpc_out_t *o, int status)
{
    char msg[160];
    bad_field = NULL;
    IFPC_OUT_FIELDS(FIN_SCALAR, FIN_VECTOR, FIN_MATRIX)
    if (bad_field) {
        snprintf(msg, sizeof msg, "status >= 0 with out.%s[%d] not finite", bad_field, bad_index);
        violated(msg, status);
    }
}

/* The part of ifpc_state_t a byte offset lies in (for the I3 report): the memory (tables, references, integrals)
   before terms, terms (the model terms of the last evaluation, read by ifpc_ref_hold), or the scratch arrays from a. */
static const char *state_part(size_t off)
{
    if (off < offsetof(ifpc_state_t, terms))
        return "the memory before terms";
    if (off < offsetof(ifpc_state_t, a))
        return "terms";
    return "the scratch from a";
}

static int all_finite_d(int n, const ifpc_real *x)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite((double)x[i]))
            return 0;
    return 1;
}

static void check_tick(int ret, const ifpc_state_t *before, const ifpc_state_t *st, const ifpc_gains_t *g,
                       const ifpc_real *theta, const ifpc_real *dtheta, const ifpc_real *base_pose,
                       const ifpc_ref_t *ref, ifpc_out_t *out)
{
    int ready = before->magic != 0 && before->ready, j;
    if (ret != out->status)
        violated("ifpc_tick's return value is not out.status", ret);
    if (!documented(ret) || (FUZZ_SELFTEST == 1 && ret == IFPC_OK)) /* selftest 1: IFPC_OK left out of I1's list */
        violated("ifpc_tick returned an undocumented status", ret);
    if (!ready && ret != IFPC_NOT_READY)
        violated("a controller that is not ready did not answer IFPC_NOT_READY", ret);
    if (ret >= 0) {
#if FUZZ_SELFTEST == 2
        out->tau[0] = (ifpc_real)NAN; /* the check must see this */
#endif
        out_finite(out, ret);
        if (!all_finite_d(NJ, theta) || !all_finite_d(NJ, dtheta) || (base_pose && !all_finite_d(16, base_pose)))
            violated("status >= 0 with a non-finite measured input", ret);
        for (j = 0; j < NJ; ++j) /* in ifpc_real, as the runtime compares */
            if (!(theta[j] >= to_real(theta_lo[j]) - g->limit_tol && theta[j] <= to_real(theta_hi[j]) + g->limit_tol))
                violated("status >= 0 with theta outside the joint limits + limit_tol", ret);
        if (ref->phase != IFPC_SINGLE && ref->phase != IFPC_DOUBLE)
            violated("status >= 0 with an invalid phase", ret);
        if (out->flags & ~(unsigned)(IFPC_FLAG_SUPPORT_DAMPED | IFPC_FLAG_EXT_DAMPED | IFPC_FLAG_REF_LIMIT | IFPC_FLAG_PHASE_SWITCH))
            violated("undocumented bits in out.flags", ret);
        if ((ret == IFPC_DAMPED) != ((out->flags & IFPC_FLAG_SUPPORT_DAMPED) != 0))
            violated("IFPC_FLAG_SUPPORT_DAMPED and status IFPC_DAMPED disagree", ret);
        if ((ref->phase != before->phase) != ((out->flags & IFPC_FLAG_PHASE_SWITCH) != 0))
            violated("IFPC_FLAG_PHASE_SWITCH does not match the phase change", ret);
        if (st->ticks != before->ticks + 1 || st->phase != ref->phase)
            violated("a successful tick did not count or record its phase", ret);
    }
#if FUZZ_SELFTEST == 3
    {
        /* the check must see a one-byte difference of the memory */
        static ifpc_state_t flipped;
        memcpy(&flipped, before, sizeof flipped);
        flipped.ticks ^= 1;
        before = &flipped;
    }
#endif
    if (ret < 0) {
        const unsigned char *a = (const unsigned char *)before, *b = (const unsigned char *)st;
        size_t n = IFPC_STATE_MEMORY_BYTES;
        if (memcmp(a, b, n) != 0) {
            char msg[200];
            size_t k = 0;
            while (a[k] == b[k])
                ++k;
            snprintf(msg, sizeof msg, "status < 0 but ifpc_state_t changed (first byte %zu of %zu, in %s)", k,
                     sizeof *st, state_part(k));
            violated(msg, ret);
        }
        if (ready && (memcmp(out->theta_ref, before->theta_ref, sizeof out->theta_ref) ||
                      memcmp(out->dtheta_ref, before->dtheta_ref, sizeof out->dtheta_ref) ||
                      memcmp(out->ddtheta_ref, before->ddtheta_ref, sizeof out->ddtheta_ref) ||
                      memcmp(out->tau, before->tau, sizeof out->tau)))
            violated("status < 0 but out does not hold the last valid references", ret);
    }
}

/* -- the fuzz target ----------------------------------------------------------------------- */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static ifpc_state_t st, snap;
    static ifpc_gains_t g, g_prev;
    static ifpc_ref_t ref, hold, r_lo, r_hi;
    static ifpc_out_t out;
    static ifpc_terms_t kin;
    rd_t rd, *r = &rd;
    ifpc_real theta[NJ], dtheta[NJ], th_lo[NJ], th_hi[NJ], dth_lo[NJ], dth_hi[NJ], zero[NJ];
    ifpc_real dt = to_real(0.005);
    unsigned h;
    int n_ticks, second_foot = -1, status, t, j;

    setup_once();
    rd.p = data;
    rd.n = size;
    memset(&st, 0, sizeof st);
    h = rd_u8(r);
    n_ticks = 1 + (int)(h & 7);
    switch ((h >> 3) & 3) {
    case 1: second_foot = model_foot; break;
    case 2: second_foot = NE > 0 ? (int)(rd_u8(r) % (unsigned)(NE > 0 ? NE : 1)) : -1; break;
    case 3: second_foot = rd_i8(r); break;
    default: break;
    }
    switch ((h >> 5) & 3) {
    case 1: dt = to_real(0.001); break;
    case 2: dt = to_real(0.02); break;
    case 3: dt = to_real(dec_elem(r, 0.005, 1e-4, 0.05)); break;
    default: break;
    }
    cur_tick = -1;
    status = ifpc_init(&st, dt, second_foot);
    if (trace)
        fprintf(stderr, "init dt %g second_foot %d status %d\n", (double)dt, second_foot, status);
    if (status != IFPC_OK && status != IFPC_BAD_ARG && status != IFPC_BAD_MODEL)
        violated("ifpc_init returned a status it does not document", status);

    for (j = 0; j < NJ; ++j) {
        theta[j] = to_real(posture0[j]);
        dtheta[j] = zero[j] = 0;
        th_lo[j] = to_real(theta_lo[j]);
        th_hi[j] = to_real(theta_hi[j]);
    }
    if (h & 0x80) {
        ifpc_real tmp[NJ];
        for (j = 0; j < NJ; ++j) {
            dth_lo[j] = to_real(-2.0);
            dth_hi[j] = to_real(2.0);
        }
        dec_reals(r, NJ, tmp, theta, th_lo, th_hi);
        memcpy(theta, tmp, sizeof theta);
        dec_reals(r, NJ, tmp, zero, dth_lo, dth_hi);
        memcpy(dtheta, tmp, sizeof dtheta);
    }
    status = ifpc_reset(&st, theta, dtheta);
    if (trace)
        fprintf(stderr, "reset status %d\n", status);
    if (!documented(status))
        violated("ifpc_reset returned an undocumented status", status);
    for (j = 0; j < NJ; ++j) {
        dth_lo[j] = to_real(-5.0);
        dth_hi[j] = to_real(5.0);
    }
    memcpy(&g, &g_def, sizeof g);

    for (t = 0; t < n_ticks; ++t) {
        ifpc_real th_in[NJ], dth_in[NJ], pose[16];
        const ifpc_real *base_pose = NULL;
        unsigned tb = rd_u8(r);
        cur_tick = t;
        dec_reals(r, NJ, th_in, theta, th_lo, th_hi);
        dec_reals(r, NJ, dth_in, dtheta, dth_lo, dth_hi);
        if (tb & 4) {
            status = ifpc_reset(&st, th_in, dth_in);
            if (trace)
                fprintf(stderr, "tick %d reset status %d\n", t, status);
            if (!documented(status))
                violated("ifpc_reset returned an undocumented status", status);
        }
        if (tb & 3) {
            IFPC_TERMS(th_in, dth_in, &kin);
            memcpy(pose, kin.base_pose, sizeof pose);
            if ((tb & 3) >= 2)
                dec_pose(r, pose, kin.base_pose);
            base_pose = pose;
        }
        ifpc_ref_hold(&st, &hold);
        ref_ranges(&hold, &r_span, &r_lo, &r_hi);
        dec_ref(r, &ref, &hold, &r_lo, &r_hi);
        memcpy(&g_prev, &g, sizeof g);
        dec_gains(r, &g, &g_prev, &g_lo, &g_hi);

        memcpy(&snap, &st, sizeof st);
        if (tb & 8) {
            /* one NULL argument instead of a tick: IFPC_BAD_ARG, nothing changed (I1, I3, I4) */
            unsigned which = (tb >> 4) % 6;
            status = ifpc_tick(which == 0 ? NULL : &st, which == 1 ? NULL : &g, which == 2 ? NULL : th_in,
                               which == 3 ? NULL : dth_in, base_pose, which == 4 ? NULL : &ref, which == 5 ? NULL : &out);
            if (trace)
                fprintf(stderr, "tick %d phase %d base_pose %d status %d flags %u null %u\n", t, ref.phase,
                        base_pose != NULL, status, which == 5 ? 0u : out.flags, which);
            if (status != IFPC_BAD_ARG)
                violated("a NULL argument did not give IFPC_BAD_ARG", status);
            if (memcmp(&snap, &st, sizeof st))
                violated("status < 0 (a NULL argument) but ifpc_state_t changed", status);
            if (which != 5 && out.status != status)
                violated("ifpc_tick's return value is not out.status", status);
            if (which >= 1 && which <= 4 && snap.magic != 0 && snap.ready &&
                (memcmp(out.theta_ref, snap.theta_ref, sizeof out.theta_ref) ||
                 memcmp(out.dtheta_ref, snap.dtheta_ref, sizeof out.dtheta_ref) ||
                 memcmp(out.ddtheta_ref, snap.ddtheta_ref, sizeof out.ddtheta_ref) || memcmp(out.tau, snap.tau, sizeof out.tau)))
                violated("status < 0 (a NULL argument, controller given) but out does not hold the last valid references",
                         status);
            continue;
        }
        status = ifpc_tick(&st, &g, th_in, dth_in, base_pose, &ref, &out);
        if (trace)
            fprintf(stderr, "tick %d phase %d base_pose %d status %d flags %u\n", t, ref.phase, base_pose != NULL,
                    status, out.flags);
        check_tick(status, &snap, &st, &g, th_in, dth_in, base_pose, &ref, &out);
#if FUZZ_SELFTEST == 4
        {
            volatile int big = INT_MAX; /* UBSan must stop the run here */
            big = big + (int)(size > 0 || t >= 0);
            (void)big;
        }
#elif FUZZ_SELFTEST == 5
        {
            const ifpc_real *volatile p = th_in; /* through a pointer: ASan, not -fsanitize=bounds, must stop the run */
            volatile int k = NJ;
            volatile ifpc_real past = p[k];
            (void)past;
        }
#endif
        if (status >= 0) {
            memcpy(theta, out.theta_ref, sizeof theta);
            memcpy(dtheta, out.dtheta_ref, sizeof dtheta);
        } else {
            memcpy(theta, th_in, sizeof theta);
            memcpy(dtheta, dth_in, sizeof dtheta);
        }
    }
    return 0;
}
