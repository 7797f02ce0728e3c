/* cfmmr_fusion.c - tier S of one axle: EKF (docs/algorithms.md 6.1), relative position
 * sensor (6.2, reference-paper eq. 21), covariance intersection (6.3), OD.
 * Python twin: components/fusion/ (ekf.py, rps.py, ci.py, sensor_fusion.py);
 * the scalar parts use the same operations in the same order. rps.py builds its
 * matrices with numpy (pinv by SVD, leggauss, BLAS products); here they come from
 * a Householder QR and Newton on P_16, equal to rounding (~1e-16 relative).
 * Symmetric 3 x 3 matrices are 6-arrays of the upper triangle (11,12,13,22,23,33). */
#include "cfmmr_fusion.h"
#include "cfmmr_decimal.h"
#include "cfmmr_internal.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define NQ CFMMR_FUSION_QUADRATURE_NODES
#define MAXG CFMMR_FUSION_MAX_GAUGES

static const double PI = 3.14159265358979323846;

/* ==================================================================== ci.py (6.3) */

static double sym3_det(const double P[6])
{
    double a = P[0], b = P[1], c = P[2], d = P[3], e = P[4], f = P[5];
    return a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d);
}

/* Adjugate (det * inverse) of a symmetric 3 x 3 matrix. */
static void sym3_adj(const double P[6], double out[6])
{
    double a = P[0], b = P[1], c = P[2], d = P[3], e = P[4], f = P[5];
    out[0] = d * f - e * e; out[1] = c * e - b * f; out[2] = b * e - c * d;
    out[3] = a * f - c * c; out[4] = b * c - a * e; out[5] = a * d - b * b;
}

static int sym3_inv(const double P[6], double out[6], char *err, size_t nerr)
{
    double det = sym3_det(P), k, adj[6];
    char b[40];
    int i;
    if (!(det > 0.0))
        return cfmmr_fail(err, nerr, CFMMR_ERR_NONFINITE,
                          "matrix is not positive definite (det %s)", cfmmr_repr(det, b));
    k = 1.0 / det;
    sym3_adj(P, adj);
    for (i = 0; i < 6; ++i)
        out[i] = k * adj[i];
    return CFMMR_OK;
}

/* Positive definite by Sylvester's leading minors (and finite). */
static int sym3_is_pd(const double P[6])
{
    double a = P[0], b = P[1], c = P[2], d = P[3], e = P[4], f = P[5];
    return (a - a == 0.0 && b - b == 0.0 && c - c == 0.0 && d - d == 0.0 && e - e == 0.0
            && f - f == 0.0 && a > 0.0 && a * d - b * b > 0.0
            && a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d) > 0.0);
}

static void sym3_mul_vec(const double P[6], const double v[3], double out[3])
{
    double a = P[0], b = P[1], c = P[2], d = P[3], e = P[4], f = P[5];
    double x = v[0], y = v[1], z = v[2];
    out[0] = a * x + b * y + c * z;
    out[1] = b * x + d * y + e * z;
    out[2] = c * x + e * y + f * z;
}

/* J P J^T for J = [[j00, j01, j02], [j10, j11, j12], [0, 0, j22]] (ci.py _congruence_z). */
static void congruence_z(double j00, double j01, double j02, double j10, double j11,
                         double j12, double j22, const double P[6], double out[6])
{
    double a = P[0], b = P[1], c = P[2], d = P[3], e = P[4], f = P[5];
    double r00 = j00 * a + j01 * b + j02 * c;
    double r01 = j00 * b + j01 * d + j02 * e;
    double r02 = j00 * c + j01 * e + j02 * f;
    double r10 = j10 * a + j11 * b + j12 * c;
    double r11 = j10 * b + j11 * d + j12 * e;
    double r12 = j10 * c + j11 * e + j12 * f;
    out[0] = r00 * j00 + r01 * j01 + r02 * j02;
    out[1] = r00 * j10 + r01 * j11 + r02 * j12;
    out[2] = r02 * j22;
    out[3] = r10 * j10 + r11 * j11 + r12 * j12;
    out[4] = r12 * j22;
    out[5] = j22 * f * j22;
}

static void sym3_add(const double A[6], const double B[6], double out[6])
{
    int i;
    for (i = 0; i < 6; ++i)
        out[i] = A[i] + B[i];
}

/* zeta = (-)z and J_inv R J_inv^T (6.3, axle 2). */
static void invert_pose(const double z[3], const double R[6], double inv[3], double Rinv[6])
{
    double zx = z[0], zy = z[1], zp = z[2];
    double c = cos(zp), s = sin(zp);
    inv[0] = -(c * zx + s * zy);
    inv[1] = s * zx - c * zy;
    inv[2] = -zp;
    congruence_z(-c, -s, s * zx - c * zy, s, -c, c * zx + s * zy, -1.0, R, Rinv);
}

/* b = x_j (+) zeta and P_b = J_1 P_j J_1^T + J_2 R_zeta J_2^T (6.3). */
static void compose(const double xj[3], const double Pj[6], const double zeta[3],
                    const double Rz[6], double b[3], double Pb[6])
{
    double x = xj[0], y = xj[1], p = xj[2], zx = zeta[0], zy = zeta[1], zp = zeta[2];
    double c = cos(p), s = sin(p), P1[6], P2[6];
    b[0] = x + c * zx - s * zy;
    b[1] = y + s * zx + c * zy;
    b[2] = p + zp;
    congruence_z(1.0, 0.0, -s * zx - c * zy, 0.0, 1.0, c * zx - s * zy, 1.0, Pj, P1);
    congruence_z(c, -s, 0.0, s, c, 0.0, 1.0, Rz, P2);
    sym3_add(P1, P2, Pb);
}

static double tr_sym3(const double X[6], const double Y[6])
{
    return (X[0] * Y[0] + X[3] * Y[3] + X[5] * Y[5]
            + 2.0 * (X[1] * Y[1] + X[2] * Y[2] + X[4] * Y[4]));
}

/* omega* = argmax_{[0,1]} det(Ib + omega (Ia - Ib)) by golden section (ci.py ci_weight). */
static double ci_weight(const double Ia[6], const double Ib[6], double tol)
{
    const double g = (sqrt(5.0) - 1.0) / 2.0;
    double D[6], aA[6], aD[6], c0, c1, c2, c3, lo = 0.0, hi = 1.0, x1, x2, f1, f2, w, best,
           fbest, f_one;
    int i;
    for (i = 0; i < 6; ++i)
        D[i] = Ia[i] - Ib[i];
    /* det(A + wD) = det A + w tr(adj(A) D) + w^2 tr(A adj(D)) + w^3 det D */
    sym3_adj(Ib, aA);
    sym3_adj(D, aD);
    c0 = sym3_det(Ib);
    c1 = tr_sym3(aA, D);
    c2 = tr_sym3(Ib, aD);
    c3 = sym3_det(D);
    x1 = hi - g * (hi - lo);
    x2 = lo + g * (hi - lo);
    f1 = c0 + x1 * (c1 + x1 * (c2 + x1 * c3));
    f2 = c0 + x2 * (c1 + x2 * (c2 + x2 * c3));
    while (hi - lo > tol) {
        if (f1 < f2) {
            lo = x1; x1 = x2; f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = c0 + x2 * (c1 + x2 * (c2 + x2 * c3));
        } else {
            hi = x2; x2 = x1; f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = c0 + x1 * (c1 + x1 * (c2 + x1 * c3));
        }
    }
    w = 0.5 * (lo + hi);
    best = w;
    fbest = c0 + w * (c1 + w * (c2 + w * c3));
    if (c0 > fbest) {
        best = 0.0;
        fbest = c0;
    }
    f_one = c0 + 1.0 * (c1 + 1.0 * (c2 + 1.0 * c3));
    if (f_one > fbest)
        best = 1.0;
    return best;
}

/* x_CI, P_CI, omega* (6.3, innovation form, angle of b (-) a wrapped). */
static int covariance_intersection(const double a[3], const double Pa[6], const double b[3],
                                   const double Pb[6], double tol, double x[3], double P[6],
                                   double *omega, char *err, size_t nerr)
{
    double Ia[6], Ib[6], M[6], r[3], t[3], g[3], w, k;
    int i, rc;
    if ((rc = sym3_inv(Pa, Ia, err, nerr)) || (rc = sym3_inv(Pb, Ib, err, nerr)))
        return rc;
    w = ci_weight(Ia, Ib, tol);
    k = 1.0 - w;
    for (i = 0; i < 6; ++i)
        M[i] = w * Ia[i] + k * Ib[i];
    if ((rc = sym3_inv(M, P, err, nerr)) != CFMMR_OK)
        return rc;
    r[0] = b[0] - a[0];
    r[1] = b[1] - a[1];
    r[2] = cfmmr_wrap_angle(b[2] - a[2]);
    sym3_mul_vec(Ib, r, t);
    sym3_mul_vec(P, t, g);
    x[0] = a[0] + k * g[0];
    x[1] = a[1] + k * g[1];
    x[2] = cfmmr_wrap_angle(a[2] + k * g[2]);
    *omega = w;
    return CFMMR_OK;
}

/* (-)x_j (+) a and Jj Pj Jj^T + Ja Pa Ja^T (ci.py relative_pose). */
static void relative_pose(const double xj[3], const double Pj[6], const double a[3],
                          const double Pa[6], double z[3], double Pz[6])
{
    double x = xj[0], y = xj[1], p = xj[2], c = cos(p), s = sin(p);
    double dx = a[0] - x, dy = a[1] - y, P1[6], P2[6];
    z[0] = c * dx + s * dy;
    z[1] = -s * dx + c * dy;
    z[2] = cfmmr_wrap_angle(a[2] - p);
    congruence_z(-c, -s, -s * dx + c * dy, s, -c, -c * dx - s * dy, -1.0, Pj, P1);
    congruence_z(c, s, 0.0, -s, c, 0.0, 1.0, Pa, P2);
    sym3_add(P1, P2, Pz);
}

/* a + Pa (Pa + Pb)^-1 (b (-) a): own share of the correction (ci.py kalman_share). */
static int kalman_share(const double a[3], const double Pa[6], const double b[3],
                        const double Pb[6], double out[3], char *err, size_t nerr)
{
    double S[6], Si[6], r[3], t[3], g[3];
    int rc;
    sym3_add(Pa, Pb, S);
    r[0] = b[0] - a[0];
    r[1] = b[1] - a[1];
    r[2] = cfmmr_wrap_angle(b[2] - a[2]);
    if ((rc = sym3_inv(S, Si, err, nerr)) != CFMMR_OK)
        return rc;
    sym3_mul_vec(Si, r, t);
    sym3_mul_vec(Pa, t, g);
    out[0] = a[0] + g[0];
    out[1] = a[1] + g[1];
    out[2] = cfmmr_wrap_angle(a[2] + g[2]);
    return CFMMR_OK;
}

/* ==================================================================== ekf.py (6.1) */

static const char *const EKF_X_NAMES[5] = {"ekf X[x]", "ekf X[y]", "ekf X[phi]", "ekf X[v]",
                                           "ekf X[omega]"};

static void ekf_reset(CfmmrFusionEkf *k, const CfmmrFusionParams *p, double x0, double y0,
                      double phi0)
{
    const double *v = p->ekf_initial_variance;
    memset(k, 0, sizeof *k);
    k->x[0] = x0; k->x[1] = y0; k->x[2] = cfmmr_wrap_angle(phi0);
    k->P[0] = v[0]; k->P[5] = v[1]; k->P[9] = v[2]; k->P[12] = v[3]; k->P[14] = v[4];
}

static void ekf_pose_covariance(const CfmmrFusionEkf *k, double out[6])
{
    out[0] = k->P[0]; out[1] = k->P[1]; out[2] = k->P[2];
    out[3] = k->P[5]; out[4] = k->P[6]; out[5] = k->P[9];
}

/* CI feedback (6.3): overwrite the pose (and, cov != NULL, the pose covariance with
 * the pose-velocity cross covariance zeroed). */
static void ekf_set_pose(CfmmrFusionEkf *k, const double pose[3], const double *cov)
{
    k->x[0] = pose[0]; k->x[1] = pose[1]; k->x[2] = cfmmr_wrap_angle(pose[2]);
    if (cov == NULL)
        return;
    k->P[0] = cov[0]; k->P[1] = cov[1]; k->P[2] = cov[2]; k->P[3] = 0.0; k->P[4] = 0.0;
    k->P[5] = cov[3]; k->P[6] = cov[4]; k->P[7] = 0.0; k->P[8] = 0.0;
    k->P[9] = cov[5]; k->P[10] = 0.0; k->P[11] = 0.0;
}

/* Update with z = delta theta / dt, then predict over dt (ekf.py step, 6.1). */
static int ekf_step(CfmmrFusionEkf *K, const CfmmrFusionParams *p,
                    const CfmmrFusionConstants *cst, double dt, double theta_left,
                    double theta_right, char *err, size_t nerr)
{
    int rc;
    double sig = p->sigma_enc, q, r, z0, z1;
    double x0, x1, x2, v, w, phi;
    double p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44;
    double a0 = 1.0 / cst->r_left, b0 = -cst->d / cst->r_left;
    double a1 = 1.0 / cst->r_right, b1 = cst->d / cst->r_right;
    double g00, g01, g10, g11, g20, g21, g30, g31, g40, g41, s00, s01, s11, k, i00, i01, i11;
    double k00, k01, k10, k11, k20, k21, k30, k31, k40, k41, y0, y1;
    double a, c, s, vdt, f02, f03, f04, f12, f13, f14, f24, qp, sv, sw, st, sa, sal;
    double b00, b01, b02, b03, b04, b11, b12, b13, b14, b22, b23, b24;
    double *P = K->P;
    /* sigma_enc >= quantisation noise of a difference of two quantised angles. */
    q = (2.0 * PI / p->encoder_cpr) / (sqrt(6.0) * dt);
    if (q > sig)
        sig = q;
    r = sig * sig;
    z0 = (theta_left - K->theta_prev[0]) / dt;
    z1 = (theta_right - K->theta_prev[1]) / dt;
    K->theta_prev[0] = theta_left;
    K->theta_prev[1] = theta_right;

    /* ---- update: G = P H^T (5 x 2), S = H G + R, K = G S^-1 */
    x0 = K->x[0]; x1 = K->x[1]; x2 = K->x[2]; v = K->x[3]; w = K->x[4];
    p00 = P[0]; p01 = P[1]; p02 = P[2]; p03 = P[3]; p04 = P[4]; p11 = P[5]; p12 = P[6];
    p13 = P[7]; p14 = P[8]; p22 = P[9]; p23 = P[10]; p24 = P[11]; p33 = P[12]; p34 = P[13];
    p44 = P[14];
    g00 = p03 * a0 + p04 * b0; g01 = p03 * a1 + p04 * b1;
    g10 = p13 * a0 + p14 * b0; g11 = p13 * a1 + p14 * b1;
    g20 = p23 * a0 + p24 * b0; g21 = p23 * a1 + p24 * b1;
    g30 = p33 * a0 + p34 * b0; g31 = p33 * a1 + p34 * b1;
    g40 = p34 * a0 + p44 * b0; g41 = p34 * a1 + p44 * b1;
    s00 = a0 * g30 + b0 * g40 + r;
    s01 = a0 * g31 + b0 * g41;
    s11 = a1 * g31 + b1 * g41 + r;
    k = 1.0 / (s00 * s11 - s01 * s01);
    i00 = s11 * k; i01 = -s01 * k; i11 = s00 * k;                          /* S^-1 */
    k00 = g00 * i00 + g01 * i01; k01 = g00 * i01 + g01 * i11;
    k10 = g10 * i00 + g11 * i01; k11 = g10 * i01 + g11 * i11;
    k20 = g20 * i00 + g21 * i01; k21 = g20 * i01 + g21 * i11;
    k30 = g30 * i00 + g31 * i01; k31 = g30 * i01 + g31 * i11;
    k40 = g40 * i00 + g41 * i01; k41 = g40 * i01 + g41 * i11;
    y0 = z0 - (a0 * v + b0 * w);
    y1 = z1 - (a1 * v + b1 * w);
    x0 += k00 * y0 + k01 * y1;
    x1 += k10 * y0 + k11 * y1;
    phi = x2 + (k20 * y0 + k21 * y1);
    v += k30 * y0 + k31 * y1;
    w += k40 * y0 + k41 * y1;
    {
        /* A non-finite posterior stops the step here (as ekf.py, where cos(inf) is a
           math domain error), naming the state entry. */
        const double post[5] = {x0, x1, phi, v, w};
        if ((rc = cfmmr_check_results(EKF_X_NAMES, post, 5, err, nerr)) != CFMMR_OK)
            return rc;
    }
    /* P - K S K^T = P - K G^T (upper triangle) */
    p00 -= k00 * g00 + k01 * g01;
    p01 -= k00 * g10 + k01 * g11;
    p02 -= k00 * g20 + k01 * g21;
    p03 -= k00 * g30 + k01 * g31;
    p04 -= k00 * g40 + k01 * g41;
    p11 -= k10 * g10 + k11 * g11;
    p12 -= k10 * g20 + k11 * g21;
    p13 -= k10 * g30 + k11 * g31;
    p14 -= k10 * g40 + k11 * g41;
    p22 -= k20 * g20 + k21 * g21;
    p23 -= k20 * g30 + k21 * g31;
    p24 -= k20 * g40 + k21 * g41;
    p33 -= k30 * g30 + k31 * g31;
    p34 -= k30 * g40 + k31 * g41;
    p44 -= k40 * g40 + k41 * g41;

    /* ---- predict: f(X) of 6.1, F at the posterior, P = F P F^T + Q */
    a = phi + 0.5 * w * dt;
    c = cos(a);
    s = sin(a);
    vdt = v * dt;
    x0 += vdt * c;
    x1 += vdt * s;
    f02 = -vdt * s; f03 = dt * c; f04 = -vdt * dt * s / 2.0;
    f12 = vdt * c; f13 = dt * s; f14 = vdt * dt * c / 2.0;
    f24 = dt;
    /* B = F P, rows 0..2 (rows 3, 4 of F are those of I) */
    b00 = p00 + f02 * p02 + f03 * p03 + f04 * p04;
    b01 = p01 + f02 * p12 + f03 * p13 + f04 * p14;
    b02 = p02 + f02 * p22 + f03 * p23 + f04 * p24;
    b03 = p03 + f02 * p23 + f03 * p33 + f04 * p34;
    b04 = p04 + f02 * p24 + f03 * p34 + f04 * p44;
    b11 = p11 + f12 * p12 + f13 * p13 + f14 * p14;
    b12 = p12 + f12 * p22 + f13 * p23 + f14 * p24;
    b13 = p13 + f12 * p23 + f13 * p33 + f14 * p34;
    b14 = p14 + f12 * p24 + f13 * p34 + f14 * p44;
    b22 = p22 + f24 * p24;
    b23 = p23 + f24 * p34;
    b24 = p24 + f24 * p44;
    sv = p->k_s * fabs(v) * dt;
    sw = p->k_phi * fabs(w) * dt;
    st = p->k_sphi * fabs(v) * dt;
    sa = p->sigma_a * dt;
    sal = p->sigma_alpha * dt;
    qp = sv * sv + p->ekf_q_floor;
    P[0] = b00 + f02 * b02 + f03 * b03 + f04 * b04 + qp;
    P[1] = b01 + f12 * b02 + f13 * b03 + f14 * b04;
    P[2] = b02 + f24 * b04;
    P[3] = b03;
    P[4] = b04;
    P[5] = b11 + f12 * b12 + f13 * b13 + f14 * b14 + qp;
    P[6] = b12 + f24 * b14;
    P[7] = b13;
    P[8] = b14;
    P[9] = b22 + f24 * b24 + (sw * sw + st * st + p->ekf_q_floor);
    P[10] = b23;
    P[11] = b24;
    P[12] = p33 + sa * sa;
    P[13] = p34;
    P[14] = p44 + sal * sal;
    a = phi + w * dt;
    K->x[0] = x0; K->x[1] = x1; K->x[2] = cfmmr_wrap_angle(a); K->x[3] = v; K->x[4] = w;
    return CFMMR_OK;
}

/* NonFinite error naming the first non-finite entry of X or P (ekf.py check_finite). */
static int ekf_check_finite(const CfmmrFusionEkf *k, char *err, size_t nerr)
{
    static const char *const N[5] = {"x", "y", "phi", "v", "omega"};
    char name[40];
    int i, j, n = 0, rc;
    if ((rc = cfmmr_check_results(EKF_X_NAMES, k->x, 5, err, nerr)) != CFMMR_OK)
        return rc;
    for (i = 0; i < 5; ++i)
        for (j = i; j < 5; ++j, ++n)
            if (CFMMR_NONFINITE(k->P[n])) {
                strcpy(name, "ekf P[");
                strcat(name, N[i]);
                strcat(name, ",");
                strcat(name, N[j]);
                strcat(name, "]");
                return cfmmr_nonfinite(name, k->P[n], err, nerr);
            }
    return CFMMR_OK;
}

/* ==================================================================== rps.py (6.2) */

/* 16-point Gauss-Legendre nodes (ascending, as numpy's leggauss) and weights on [-1, 1]. */
static void gauss_legendre(double x[NQ], double w[NQ])
{
    int i, j, it;
    for (i = 0; i < NQ; ++i) {
        /* i-th root from the largest down; stored ascending. */
        double z = cos(PI * (i + 0.75) / (NQ + 0.5)), pp = 1.0;
        for (it = 0; it < 100; ++it) {
            double p1 = 1.0, p2 = 0.0, p3, z1;
            for (j = 1; j <= NQ; ++j) {
                p3 = p2;
                p2 = p1;
                p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
            }
            pp = NQ * (z * p1 - p2) / (z * z - 1.0);
            z1 = z;
            z = z1 - p1 / pp;
            if (fabs(z - z1) <= 1e-16)
                break;
        }
        x[NQ - 1 - i] = z;
        w[NQ - 1 - i] = 2.0 / ((1.0 - z * z) * pp * pp);
    }
}

/* A = (2 / t) pinv(V), V the g x m Vandermonde matrix (increasing powers) of the
 * gauge stations: pinv from a Householder QR, pinv = R^-1 Q^T (V has full column
 * rank: m <= g distinct stations). */
static void fit_matrix(const double *u, int g, int m, double t, double A[MAXG][MAXG])
{
    double Q[MAXG][MAXG], v0[MAXG], tau[MAXG];
    int i, j, k;
    for (i = 0; i < g; ++i)
        for (j = 0; j < m; ++j)
            Q[i][j] = j == 0 ? 1.0 : Q[i][j - 1] * u[i];
    /* Householder reflections H_k = I - tau_k v_k v_k^T, v_k = (v0_k, Q[k+1..g)[k]);
       R is left in the upper triangle of Q. */
    for (k = 0; k < m; ++k) {
        double nrm = 0.0, alpha, vv;
        for (i = k; i < g; ++i)
            nrm += Q[i][k] * Q[i][k];
        nrm = sqrt(nrm);
        alpha = Q[k][k] > 0.0 ? -nrm : nrm;
        v0[k] = Q[k][k] - alpha;
        Q[k][k] = alpha;
        vv = v0[k] * v0[k];
        for (i = k + 1; i < g; ++i)
            vv += Q[i][k] * Q[i][k];
        tau[k] = vv > 0.0 ? 2.0 / vv : 0.0;
        for (j = k + 1; j < m; ++j) {
            double dot = v0[k] * Q[k][j];
            for (i = k + 1; i < g; ++i)
                dot += Q[i][k] * Q[i][j];
            dot *= tau[k];
            Q[k][j] -= dot * v0[k];
            for (i = k + 1; i < g; ++i)
                Q[i][j] -= dot * Q[i][k];
        }
    }
    for (j = 0; j < g; ++j) {             /* column j of pinv: R c = (Q^T e_j)[0..m) */
        double y[MAXG], c[MAXG];
        for (i = 0; i < g; ++i)
            y[i] = i == j ? 1.0 : 0.0;
        for (k = 0; k < m; ++k) {
            double dot = v0[k] * y[k];
            for (i = k + 1; i < g; ++i)
                dot += Q[i][k] * y[i];
            dot *= tau[k];
            y[k] -= dot * v0[k];
            for (i = k + 1; i < g; ++i)
                y[i] -= dot * Q[i][k];
        }
        for (k = m - 1; k >= 0; --k) {
            double acc = y[k];
            for (i = k + 1; i < m; ++i)
                acc -= Q[k][i] * c[i];
            c[k] = acc / Q[k][k];
        }
        for (k = 0; k < m; ++k)
            A[k][j] = (2.0 / t) * c[k];
    }
}

/* The fixed matrices of rps.py RelativePositionSensor.__init__. */
static void rps_constants(const CfmmrFusionParams *p, CfmmrFusionConstants *c)
{
    double A[MAXG][MAXG], xq[NQ], wq[NQ], T[NQ][MAXG], jphi[MAXG];
    double L = p->frame_length;
    int g = p->n_gauges, m = p->strain_fit_degree + 1, q, i, j, k;
    memset(A, 0, sizeof A);
    fit_matrix(p->gauge_positions, g, m, p->frame_thickness, A);
    gauss_legendre(xq, wq);
    c->n_gauges = g;
    c->n_coef = m;
    for (q = 0; q < NQ; ++q) {
        double u = 0.5 * (xq[q] + 1.0), w = 0.5 * wq[q] * L;
        for (k = 0; k < m; ++k)
            T[q][k] = L * pow(u, (double)(k + 1)) / (k + 1);   /* theta(s_q) = T c */
        c->weights[q][0] = w * 1.0;
        for (k = 0; k < m; ++k)
            c->weights[q][k + 1] = w * T[q][k];
    }
    for (k = 0; k < m; ++k)
        c->dtheta_dc[k] = L / (k + 1);                           /* theta_L = theta_end c */
    for (q = 0; q < NQ; ++q)
        for (j = 0; j < g; ++j) {
            double acc = 0.0;
            for (k = 0; k < m; ++k)
                acc += T[q][k] * A[k][j];
            c->theta_map[q][j] = acc;
        }
    for (j = 0; j < g; ++j) {
        double acc = 0.0;
        for (k = 0; k < m; ++k)
            acc += c->dtheta_dc[k] * A[k][j];
        c->theta_map[NQ][j] = acc;
        jphi[j] = acc;
    }
    for (i = 0; i < m; ++i)
        for (k = 0; k < m; ++k) {
            double acc = 0.0;
            for (j = 0; j < g; ++j)
                acc += A[i][j] * A[k][j];
            c->AAt[i][k] = acc;
        }
    c->var_phi_strain_unit = 0.0;
    for (j = 0; j < g; ++j)
        c->var_phi_strain_unit += jphi[j] * jphi[j];
    for (k = 0; k < 3; ++k)
        c->rps_model_variance[k] = p->rps_model_sigma[k] * p->rps_model_sigma[k];
}

/* z_RPS = (X_N, Y_N, theta_N) and J_b Sigma_b J_b^T (rps.py measure, eq. 21 by
 * Gauss-Legendre on the fitted curvature polynomial). */
static void rps_measure(const CfmmrFusionConstants *c, double strain_noise,
                        const double *strains, double z[3], double cov[6])
{
    double theta[NQ + 1], ure[MAXG + 1], uim[MAXG + 1], jx[MAXG], jy[MAXG];
    double gx[MAXG], gy[MAXG], s2 = strain_noise * strain_noise;
    double sxx = 0.0, sxy = 0.0, sxp = 0.0, syy = 0.0, syp = 0.0;
    const double *jp = c->dtheta_dc;
    int g = c->n_gauges, m = c->n_coef, q, j, k;
    for (q = 0; q <= NQ; ++q) {
        double acc = 0.0;
        for (j = 0; j < g; ++j)
            acc += c->theta_map[q][j] * strains[j];
        theta[q] = acc;
    }
    for (k = 0; k <= m; ++k)
        ure[k] = uim[k] = 0.0;
    for (q = 0; q < NQ; ++q) {             /* u = exp(i theta) @ weights */
        double ct = cos(theta[q]), st = sin(theta[q]);
        for (k = 0; k <= m; ++k) {
            ure[k] += ct * c->weights[q][k];
            uim[k] += st * c->weights[q][k];
        }
    }
    z[0] = ure[0];
    z[1] = uim[0];
    z[2] = theta[NQ];
    for (k = 0; k < m; ++k) {              /* J_c rows: dX/dc = -Im u_m, dY/dc = Re u_m */
        jx[k] = -uim[k + 1];
        jy[k] = ure[k + 1];
    }
    for (j = 0; j < m; ++j) {
        double ax = 0.0, ay = 0.0;
        for (k = 0; k < m; ++k) {
            ax += c->AAt[j][k] * jx[k];
            ay += c->AAt[j][k] * jy[k];
        }
        gx[j] = ax;
        gy[j] = ay;
    }
    for (j = 0; j < m; ++j) {
        sxx += gx[j] * jx[j];
        sxy += gx[j] * jy[j];
        sxp += gx[j] * jp[j];
        syy += gy[j] * jy[j];
        syp += gy[j] * jp[j];
    }
    cov[0] = s2 * sxx; cov[1] = s2 * sxy; cov[2] = s2 * sxp;
    cov[3] = s2 * syy; cov[4] = s2 * syp; cov[5] = s2 * c->var_phi_strain_unit;
}

/* ============================================ odometry biases (docs/algorithms.md 2.4) */
/* numpy.random.default_rng(seed): SeedSequence(seed) -> PCG64 -> uniform draws,
 * re-implemented so that the native core draws the same per-trial biases. */

#define SS_INIT_A 0x43b0d7e5u
#define SS_MULT_A 0x931e8875u
#define SS_INIT_B 0x8b51f9ddu
#define SS_MULT_B 0x58f38dedu
#define SS_MIX_MULT_L 0xca01f9ddu
#define SS_MIX_MULT_R 0x4973f715u

static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const)
{
    value ^= *hash_const;
    *hash_const *= SS_MULT_A;
    value *= *hash_const;
    value ^= value >> 16;
    return value;
}

static uint32_t ss_mix(uint32_t x, uint32_t y)
{
    uint32_t r = SS_MIX_MULT_L * x - SS_MIX_MULT_R * y;
    r ^= r >> 16;
    return r;
}

typedef struct {
    uint64_t hi, lo;
} U128;

static U128 u128_add(U128 a, U128 b)
{
    U128 r;
    r.lo = a.lo + b.lo;
    r.hi = a.hi + b.hi + (r.lo < a.lo);
    return r;
}

static U128 u128_mul(U128 a, U128 b)
{
    /* low 128 bits of a * b */
    uint64_t a0 = a.lo & 0xffffffffu, a1 = a.lo >> 32, b0 = b.lo & 0xffffffffu, b1 = b.lo >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    U128 r;
    r.lo = (p00 & 0xffffffffu) | (mid << 32);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32) + a.hi * b.lo + a.lo * b.hi;
    return r;
}

typedef struct {
    U128 state, inc;
} Pcg64;

static void pcg64_step(Pcg64 *g)
{
    U128 mult;
    mult.hi = 2549297995355413924ull;
    mult.lo = 4865540595714422341ull;
    g->state = u128_add(u128_mul(g->state, mult), g->inc);
}

static uint64_t pcg64_next64(Pcg64 *g)
{
    uint64_t x, rot;
    pcg64_step(g);
    x = g->state.hi ^ g->state.lo;
    rot = g->state.hi >> 58;
    return (x >> rot) | (x << ((64u - rot) & 63u));
}

static void pcg64_seed(Pcg64 *g, uint32_t seed)
{
    uint32_t pool[4], hash_const = SS_INIT_A, words[8];
    uint64_t v[4];
    U128 initstate, initseq;
    int i, j;
    /* SeedSequence(seed).mix_entropy: the entropy is one 32-bit word (0 < seed < 2^32). */
    for (i = 0; i < 4; ++i)
        pool[i] = ss_hashmix(i == 0 ? seed : 0u, &hash_const);
    for (i = 0; i < 4; ++i)
        for (j = 0; j < 4; ++j)
            if (i != j)
                pool[j] = ss_mix(pool[j], ss_hashmix(pool[i], &hash_const));
    /* generate_state(4, uint64): 8 words, little-endian pairs */
    hash_const = SS_INIT_B;
    for (i = 0; i < 8; ++i) {
        uint32_t d = pool[i % 4];
        d ^= hash_const;
        hash_const *= SS_MULT_B;
        d *= hash_const;
        d ^= d >> 16;
        words[i] = d;
    }
    for (i = 0; i < 4; ++i)
        v[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
    initstate.hi = v[0]; initstate.lo = v[1];
    initseq.hi = v[2]; initseq.lo = v[3];
    /* pcg_setseq_128_srandom_r */
    g->state.hi = g->state.lo = 0;
    g->inc.hi = (initseq.hi << 1) | (initseq.lo >> 63);
    g->inc.lo = (initseq.lo << 1) | 1u;
    pcg64_step(g);
    g->state = u128_add(g->state, initstate);
    pcg64_step(g);
}

static double pcg64_uniform(Pcg64 *g, double low, double high)
{
    double u = (double)(pcg64_next64(g) >> 11) * (1.0 / 9007199254740992.0);
    return low + (high - low) * u;
}

void cfmmr_fusion_bias_factors(unsigned int seed, double wheel_radius_bias,
                               double half_axle_bias, double *f_left, double *f_right,
                               double *f_d)
{
    Pcg64 g;
    double w = wheel_radius_bias, h = half_axle_bias;
    pcg64_seed(&g, (uint32_t)seed);
    *f_left = pcg64_uniform(&g, 1.0 - w, 1.0 + w);
    *f_right = pcg64_uniform(&g, 1.0 - w, 1.0 + w);
    *f_d = pcg64_uniform(&g, 1.0 - h, 1.0 + h);
}

/* ==================================================== sensor_fusion.py (SensorFusion) */

static void make_outputs(const CfmmrFusionEkf *k, const double rps[3], double omega,
                         CfmmrFusionOutputs *o)
{
    double phi = cfmmr_wrap_angle(k->x[2]);
    o->x_s = k->x[0]; o->y_s = k->x[1]; o->phi_s = phi; o->v_s = k->x[3]; o->omega_s = k->x[4];
    o->ekf_x = k->x[0]; o->ekf_y = k->x[1]; o->ekf_phi = phi;
    o->ekf_P11 = k->P[0]; o->ekf_P12 = k->P[1]; o->ekf_P13 = k->P[2];
    o->ekf_P22 = k->P[5]; o->ekf_P23 = k->P[6]; o->ekf_P33 = k->P[9];
    o->rps_x = rps[0]; o->rps_y = rps[1]; o->rps_phi = cfmmr_wrap_angle(rps[2]);
    o->ci_omega = omega;
}

static int check_outputs(const CfmmrFusionOutputs *o, char *err, size_t nerr)
{
    static const char *const names[18] = {
        "x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y", "ekf_phi", "ekf_P11",
        "ekf_P12", "ekf_P13", "ekf_P22", "ekf_P23", "ekf_P33", "rps_x", "rps_y", "rps_phi",
        "ci_omega"};
    const double vals[18] = {o->x_s, o->y_s, o->phi_s, o->v_s, o->omega_s, o->ekf_x,
                             o->ekf_y, o->ekf_phi, o->ekf_P11, o->ekf_P12, o->ekf_P13,
                             o->ekf_P22, o->ekf_P23, o->ekf_P33, o->rps_x, o->rps_y,
                             o->rps_phi, o->ci_omega};
    return cfmmr_check_results(names, vals, 18, err, nerr);
}

/* zeta, the neighbour's pose at the other end of a segment in this axle's frame, and
 * R_zeta = strain covariance + R_model (sensor_fusion.py _segment_measurement). */
static void segment_measurement(const double mv[3], int own_is_front, const double z[3],
                                const double scov[6], double zeta[3], double Rz[6])
{
    double R[6];
    int i;
    R[0] = scov[0] + mv[0]; R[1] = scov[1]; R[2] = scov[2];
    R[3] = scov[3] + mv[1]; R[4] = scov[4]; R[5] = scov[5] + mv[2];
    if (own_is_front) {
        for (i = 0; i < 3; ++i) zeta[i] = z[i];
        for (i = 0; i < 6; ++i) Rz[i] = R[i];
    } else {
        invert_pose(z, R, zeta, Rz);
    }
}

void cfmmr_fusion_anchor_(CfmmrFusionEkf *ekf, const double mv[3], int own_is_front,
                          const double z[3], const double scov[6], const double xn[3],
                          const double Pn[6])
{
    double zeta[3], Rz[6], b[3], Pb[6];
    segment_measurement(mv, own_is_front, z, scov, zeta, Rz);
    compose(xn, Pn, zeta, Rz, b, Pb);
    ekf_set_pose(ekf, b, Pb);
}

/* Tier 2 with the neighbour at the other end of one segment (sensor_fusion.py
 * _fuse_segment): z, scov the segment's z_RPS of t_{k-1} and its strain covariance,
 * this axle the segment's front end when own_is_front, xj, Pn the neighbour's
 * estimate; moves the EKF pose (and, absolute form, its covariance). */
int cfmmr_fusion_fuse_segment_(CfmmrFusionEkf *ekf, const CfmmrFusionParams *p,
                               const double mv[3], int own_is_front, const double z[3],
                               const double scov[6], const double xj[3], const double Pn[6],
                               double *omega, char *err, size_t nerr)
{
    double zeta[3], Rz[6], a[3], Pa[6], b[3], Pb[6];
    int rc;
    segment_measurement(mv, own_is_front, z, scov, zeta, Rz);
    a[0] = ekf->x[0]; a[1] = ekf->x[1]; a[2] = ekf->x[2];
    ekf_pose_covariance(ekf, Pa);
    *omega = 1.0;
    if (!sym3_is_pd(Pa))
        return CFMMR_OK;
    if (p->ci_form == CFMMR_CI_ABSOLUTE) {
        double x_ci[3], P_ci[6];
        compose(xj, Pn, zeta, Rz, b, Pb);
        rc = covariance_intersection(a, Pa, b, Pb, p->ci_tolerance, x_ci, P_ci, omega, err, nerr);
        if (rc == CFMMR_OK)
            ekf_set_pose(ekf, x_ci, P_ci);
        return rc;
    } else {
        double z_odo[3], P_odo[6], z_ci[3], P_zci[6], pose[3];
        relative_pose(xj, Pn, a, Pa, z_odo, P_odo);
        rc = covariance_intersection(z_odo, P_odo, zeta, Rz, p->ci_tolerance, z_ci, P_zci, omega,
                                     err, nerr);
        if (rc != CFMMR_OK)
            return rc;
        compose(xj, Pn, z_ci, P_zci, b, Pb);
        if ((rc = kalman_share(a, Pa, b, Pb, pose, err, nerr)) != CFMMR_OK)
            return rc;
        ekf_set_pose(ekf, pose, NULL);
        return CFMMR_OK;
    }
}

/* Tier 2 at the previous sample time (sensor_fusion.py _fuse); returns omega*. */
static int fuse(CfmmrFusionState *s, const CfmmrFusionParams *p, const CfmmrFusionInputs *in,
                const double Pn[6], double *omega, char *err, size_t nerr)
{
    double xj[3];
    xj[0] = in->n_x; xj[1] = in->n_y; xj[2] = in->n_phi;
    return cfmmr_fusion_fuse_segment_(&s->ekf, p, s->c.rps_model_variance, p->axle == 1,
                                      s->rps_prev, s->rps_prev_cov, xj, Pn, omega, err, nerr);
}

static int check_gauges(const CfmmrFusionParams *p, char *err, size_t nerr)
{
    int j;
    if (p->n_gauges < 2 || p->n_gauges > MAXG)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter gauge_positions needs 2 to %d stations, got %d", MAXG,
                          p->n_gauges);
    for (j = 0; j < p->n_gauges; ++j) {
        double u = p->gauge_positions[j];
        if (CFMMR_NONFINITE(u) || u < 0.0 || u > 1.0)
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "parameter gauge_positions must be arc fractions in [0, 1], got "
                              "station %d = %g", j + 1, u);
        if (j > 0 && !(u > p->gauge_positions[j - 1]))
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "parameter gauge_positions must be strictly increasing (station %d)",
                              j + 1);
    }
    return CFMMR_OK;
}

static int validate(const CfmmrFusionParams *p, char *err, size_t nerr)
{
    int rc, i;
    static const char *const var_names[5] = {
        "ekf_initial_variance[0]", "ekf_initial_variance[1]", "ekf_initial_variance[2]",
        "ekf_initial_variance[3]", "ekf_initial_variance[4]"};
    static const char *const rps_names[3] = {"rps_model_sigma[0]", "rps_model_sigma[1]",
                                             "rps_model_sigma[2]"};
    if ((rc = cfmmr_check_axle(p->axle, err, nerr)) ||
        (rc = cfmmr_check_bool("", "cooperative", p->cooperative, err, nerr)) ||
        (rc = cfmmr_check_positive("", "wheel_radius", p->wheel_radius, err, nerr)) ||
        (rc = cfmmr_check_positive("", "half_axle_length", p->half_axle_length, err, nerr)))
        return rc;
    if (p->encoder_cpr < 1)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter encoder_cpr must be an integer >= 1, got %d", p->encoder_cpr);
    if ((rc = cfmmr_check_positive("", "frame_length", p->frame_length, err, nerr)) ||
        (rc = cfmmr_check_positive("", "frame_thickness", p->frame_thickness, err, nerr)) ||
        (rc = check_gauges(p, err, nerr)))
        return rc;
    if (p->bias_seed < 0)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter bias_seed must be an integer >= 0, got %d", p->bias_seed);
    if ((rc = cfmmr_check_finite("", "x0", p->x0, err, nerr)) ||
        (rc = cfmmr_check_finite("", "y0", p->y0, err, nerr)) ||
        (rc = cfmmr_check_finite("", "phi0", p->phi0, err, nerr)))
        return rc;
    if (p->strain_fit_degree < 0 || p->strain_fit_degree > p->n_gauges - 1)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter strain_fit_degree must be an integer in [0, %d] for %d "
                          "gauges, got %d", p->n_gauges - 1, p->n_gauges, p->strain_fit_degree);
    if ((rc = cfmmr_check_positive("", "ci_tolerance", p->ci_tolerance, err, nerr)))
        return rc;
    if (p->ci_form != CFMMR_CI_RELATIVE && p->ci_form != CFMMR_CI_ABSOLUTE)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter ci_form must be relative (%d) or absolute (%d), got %d",
                          CFMMR_CI_RELATIVE, CFMMR_CI_ABSOLUTE, p->ci_form);
    if ((rc = cfmmr_check_positive("", "sigma_a", p->sigma_a, err, nerr)) ||
        (rc = cfmmr_check_positive("", "sigma_alpha", p->sigma_alpha, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "k_s", p->k_s, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "k_phi", p->k_phi, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "k_sphi", p->k_sphi, err, nerr)) ||
        (rc = cfmmr_check_positive("", "sigma_enc", p->sigma_enc, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "strain_noise", p->strain_noise, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "wheel_radius_bias", p->wheel_radius_bias, err, nerr)) ||
        (rc = cfmmr_check_nonnegative("", "half_axle_bias", p->half_axle_bias, err, nerr)) ||
        (rc = cfmmr_check_finite("", "ekf_q_floor", p->ekf_q_floor, err, nerr)))
        return rc;
    for (i = 0; i < 5; ++i)
        if ((rc = cfmmr_check_finite("", var_names[i], p->ekf_initial_variance[i], err, nerr)))
            return rc;
    for (i = 0; i < 3; ++i)
        if ((rc = cfmmr_check_finite("", rps_names[i], p->rps_model_sigma[i], err, nerr)))
            return rc;
    return CFMMR_OK;
}

/* ---- shared with the N-axle S (cfmmr_naxle_fusion.c) through cfmmr_internal.h ---- */

int cfmmr_fusion_validate_(const CfmmrFusionParams *p, char *err, size_t nerr)
{
    return validate(p, err, nerr);
}

void cfmmr_fusion_setup_(const CfmmrFusionParams *p, CfmmrFusionConstants *c,
                         CfmmrFusionEkf *ekf)
{
    double fl = 1.0, fr = 1.0, fd = 1.0;
    if (p->bias_seed != 0)
        cfmmr_fusion_bias_factors((unsigned int)p->bias_seed, p->wheel_radius_bias,
                                  p->half_axle_bias, &fl, &fr, &fd);
    c->r_left = p->wheel_radius * fl;
    c->r_right = p->wheel_radius * fr;
    c->d = p->half_axle_length * fd;
    rps_constants(p, c);
    ekf_reset(ekf, p, p->x0, p->y0, p->phi0);
}

void cfmmr_fusion_rps_measure_(const CfmmrFusionConstants *c, double strain_noise,
                               const double *strains, double z[3], double cov[6])
{
    rps_measure(c, strain_noise, strains, z, cov);
}

int cfmmr_fusion_sym3_is_pd_(const double P[6])
{
    return sym3_is_pd(P);
}

int cfmmr_fusion_ekf_step_(CfmmrFusionEkf *ekf, const CfmmrFusionParams *p,
                           const CfmmrFusionConstants *c, double dt, double theta_left,
                           double theta_right, char *err, size_t nerr)
{
    return ekf_step(ekf, p, c, dt, theta_left, theta_right, err, nerr);
}

int cfmmr_fusion_ekf_check_finite_(const CfmmrFusionEkf *ekf, char *err, size_t nerr)
{
    return ekf_check_finite(ekf, err, nerr);
}

int cfmmr_fusion_init(CfmmrFusionState *s, const CfmmrFusionParams *p, char *err, size_t nerr)
{
    double zero[MAXG], rps[3], cov[6];
    int rc = validate(p, err, nerr);
    if (rc != CFMMR_OK)
        return rc;
    memset(s, 0, sizeof *s);
    cfmmr_fusion_setup_(p, &s->c, &s->ekf);
    memset(zero, 0, sizeof zero);
    rps_measure(&s->c, p->strain_noise, zero, rps, cov);
    make_outputs(&s->ekf, rps, 1.0, &s->out);
    return CFMMR_OK;
}

static int check_inputs(const CfmmrFusionInputs *in, int g, char *err, size_t nerr)
{
    static const char *const enc[2] = {"theta_left", "theta_right"};
    static const char *const strain[MAXG] = {"strain1", "strain2", "strain3", "strain4",
                                             "strain5", "strain6", "strain7", "strain8"};
    static const char *const nb[9] = {"n_x", "n_y", "n_phi", "n_P11", "n_P12", "n_P13",
                                      "n_P22", "n_P23", "n_P33"};
    const double e[2] = {in->theta_left, in->theta_right};
    const double n[9] = {in->n_x, in->n_y, in->n_phi, in->n_P11, in->n_P12, in->n_P13,
                         in->n_P22, in->n_P23, in->n_P33};
    int rc;
    if ((rc = cfmmr_check_inputs(enc, e, 2, err, nerr)) ||
        (rc = cfmmr_check_inputs(strain, in->strain, (size_t)g, err, nerr)))
        return rc;
    return cfmmr_check_inputs(nb, n, 9, err, nerr);
}

int cfmmr_fusion_step(CfmmrFusionState *s, const CfmmrFusionParams *p,
                      const CfmmrFusionInputs *in, double dt, CfmmrFusionOutputs *out,
                      char *err, size_t nerr)
{
    CfmmrFusionState t;
    double rps[3], cov[6], omega = 1.0;
    int rc;
    if ((rc = cfmmr_check_dt(dt, err, nerr)) || (rc = check_inputs(in, s->c.n_gauges, err, nerr)))
        return rc;
    t = *s;                       /* work on a copy: a refused step leaves s as it was */
    t.in = *in;
    rps_measure(&t.c, p->strain_noise, in->strain, rps, cov);            /* 6.2, eq. 21 */
    if (p->cooperative && t.has_rps_prev) {                              /* 6.3 */
        double Pn[6];
        Pn[0] = in->n_P11; Pn[1] = in->n_P12; Pn[2] = in->n_P13;
        Pn[3] = in->n_P22; Pn[4] = in->n_P23; Pn[5] = in->n_P33;
        if (sym3_is_pd(Pn) && (rc = fuse(&t, p, in, Pn, &omega, err, nerr)) != CFMMR_OK)
            return rc;
    }
    t.has_rps_prev = 1;
    memcpy(t.rps_prev, rps, sizeof rps);
    memcpy(t.rps_prev_cov, cov, sizeof cov);
    if ((rc = ekf_step(&t.ekf, p, &t.c, dt, in->theta_left, in->theta_right, err, nerr)))
        return rc;                                                       /* 6.1 */
    make_outputs(&t.ekf, rps, omega, &t.out);
    if ((rc = check_outputs(&t.out, err, nerr)) || (rc = ekf_check_finite(&t.ekf, err, nerr)))
        return rc;
    t.k += 1.0;
    *s = t;
    if (out != NULL)
        *out = t.out;
    return CFMMR_OK;
}

void cfmmr_fusion_outputs(const CfmmrFusionState *s, CfmmrFusionOutputs *out)
{
    *out = s->out;
}

/* The language of gauge_positions, shared with parameters.parse_gauge_positions
 * (tests/components/gauge_positions_cases.py holds the cases both are held to):
 * fields separated by ',', each blank or one decimal number with spaces or tabs
 * around it; a blank field is skipped. A number is
 *     [+-]? (digits ['.' digits?] | '.' digits) ([eE] [+-]? digits)?
 * of at most GAUGE_NUMBER_MAX characters, '.' the decimal point whatever the
 * host's locale (an FMU host may run under a locale whose decimal point is ','),
 * converted to the nearest double as float() does (cfmmr_decimal.h).
 * No hexadecimal, inf, nan or digit separators. At most MAXG numbers. */
#define GAUGE_NUMBER_MAX CFMMR_DECIMAL_MAX

static int is_digit(char ch) { return ch >= '0' && ch <= '9'; }

/* Length of the number at c, 0 if there is none. */
static size_t scan_number(const char *c)
{
    size_t n = 0, digits = 0;
    if (c[n] == '+' || c[n] == '-')
        ++n;
    for (; is_digit(c[n]); ++n)
        ++digits;
    if (c[n] == '.')
        for (++n; is_digit(c[n]); ++n)
            ++digits;
    if (digits == 0)
        return 0;
    if (c[n] == 'e' || c[n] == 'E') {
        size_t m = n + 1, exp_digits = 0;
        if (c[m] == '+' || c[m] == '-')
            ++m;
        for (; is_digit(c[m]); ++m)
            ++exp_digits;
        if (exp_digits == 0)
            return 0;
        n = m;
    }
    return n;
}

int cfmmr_fusion_parse_gauge_positions(const char *text, CfmmrFusionParams *p, char *err,
                                       size_t nerr)
{
    CfmmrFusionParams t = *p;
    const char *c = text;
    int n = 0, rc;
    for (;;) {
        size_t len;
        while (*c == ' ' || *c == '\t')
            ++c;
        if (*c == ',' || *c == '\0') {   /* a blank field: skipped */
            if (*c == '\0')
                break;
            ++c;
            continue;
        }
        len = scan_number(c);
        if (len == 0)
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "gauge_positions must be comma-separated decimal numbers, got \"%s\"",
                              text);
        if (len > GAUGE_NUMBER_MAX)
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "gauge_positions: station %d has more than %d characters", n + 1,
                              GAUGE_NUMBER_MAX);
        if (n == MAXG)
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "parameter gauge_positions has more than %d stations", MAXG);
        t.gauge_positions[n++] = cfmmr_decimal_to_double(c, len);
        c += len;
        while (*c == ' ' || *c == '\t')
            ++c;
        if (*c != ',' && *c != '\0')
            return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                              "gauge_positions must be comma-separated decimal numbers, got \"%s\"",
                              text);
    }
    t.n_gauges = n;
    if ((rc = check_gauges(&t, err, nerr)) != CFMMR_OK)
        return rc;
    *p = t;
    return CFMMR_OK;
}
