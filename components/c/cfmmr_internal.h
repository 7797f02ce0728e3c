/* cfmmr_internal.h - helpers shared by the C cores' implementations (not API). */
#ifndef CFMMR_INTERNAL_H
#define CFMMR_INTERNAL_H

#include <stddef.h>

/* x - x is nan for nan and +-inf and 0 otherwise (the Python cores' test). */
#define CFMMR_NONFINITE(x) ((x) - (x) != 0.0)

/* printf-style message into err (truncated, always NUL-terminated); returns code. */
int cfmmr_fail(char *err, size_t nerr, int code, const char *fmt, ...);

/* A double as Python's repr spells the non-finite ones ("nan", "inf", "-inf"),
 * %.17g otherwise, into buf (>= 32 bytes); returns buf. */
const char *cfmmr_repr(double v, char *buf);

/* Parameter checks, worded as components/checks.py; 0 when valid. */
int cfmmr_check_finite(const char *owner, const char *name, double v, char *err, size_t nerr);
int cfmmr_check_positive(const char *owner, const char *name, double v, char *err, size_t nerr);
int cfmmr_check_nonnegative(const char *owner, const char *name, double v, char *err,
                            size_t nerr);
int cfmmr_check_bool(const char *owner, const char *name, int v, char *err, size_t nerr);
int cfmmr_check_axle(int axle, char *err, size_t nerr);

/* CFMMR_ERR_INPUT "input <names[i]> is nan" for the first non-finite values[i], else 0. */
int cfmmr_check_inputs(const char *const *names, const double *values, size_t n, char *err,
                       size_t nerr);
/* CFMMR_ERR_NONFINITE "non-finite intermediate <names[i]> = inf from finite inputs
 * (step not taken)" for the first non-finite values[i] (components/checks.py
 * check_results), else 0. */
int cfmmr_check_results(const char *const *names, const double *values, size_t n, char *err,
                        size_t nerr);
int cfmmr_nonfinite(const char *name, double value, char *err, size_t nerr);
/* dt must be finite and > 0. */
int cfmmr_check_dt(double dt, char *err, size_t nerr);

/* ---- blocks of the two-axle cores that the N-axle cores (cfmmr_naxle*.c) run as
 * they are, so that two axles give the same operations (the trailing _ marks them
 * as not API). Each group is declared when its tier's header was included before
 * this one: this header includes none, so that a two-axle core's files (which a
 * native FMU collects by following the includes) stay its own. ---- */

#ifdef CFMMR_KINEMATIC_H
/* cfmmr_kinematic.c: the parameter checks; R's reference (polar coordinates,
 * eq. 10 with its guards, kappa_r held through standstill); the two-axle closed
 * forms of eq. (12) and 4.4 (q = x1, y1, phi1, x2, y2, phi2); the FB variant's
 * velocity of R from the axles 1 and 2 given. */
int cfmmr_kinematic_validate_(const CfmmrKinematicParams *p, char *err, size_t nerr);
int cfmmr_kinematic_r_law_(const CfmmrKinematicParams *p, double x, double y, double phi,
                           double v_prev, double kappa_prev, double x_d, double y_d,
                           double phi_d, double v_d, double kappa_d, double *e, double *theta,
                           double *alpha, double *v_out, double *w_out, double *kappa_out,
                           char *err, size_t nerr);
void cfmmr_kinematic_axle_reference_velocities_(double v_r, double omega_r, double psi,
                                                double psi_dot, double frame_length, int exact,
                                                double *v1, double *w1, double *v2, double *w2);
void cfmmr_kinematic_axle_reference_postures_(double x_r, double y_r, double phi_r,
                                              double psi, double frame_length, double q[6]);
/* The reference integrator's step (3.6): q_r = (x, y, phi) over dt with (v_r,
 * omega_r), or, FB (7), with R's velocity from the axle estimates front and rear =
 * (v_s, omega_s, phi_s); both checked, phi wrapped. */
int cfmmr_kinematic_advance_(int velocity_feedback, double v_r, double omega_r,
                             const double front[3], const double rear[3], double dt, double *x,
                             double *y, double *phi, char *err, size_t nerr);
void cfmmr_kinematic_sensed_velocity_of_r_(double v_s1, double omega_s1, double phi_s1,
                                           double v_s2, double omega_s2, double phi_s2,
                                           double *v, double *w);
#endif

#ifdef CFMMR_DYNAMIC_H
/* cfmmr_dynamic.c: the parameter checks; the two-axle |F_K| (axle p->axle with its
 * neighbour in x_n .. phi_n); one step of the law given this axle's |F_K| = fk. */
int cfmmr_dynamic_validate_(const CfmmrDynamicParams *p, char *err, size_t nerr);
double cfmmr_dynamic_frame_force_norm_(const CfmmrDynamicParams *p, const CfmmrDynamicInputs *i);
int cfmmr_dynamic_law_(const CfmmrDynamicParams *p, const CfmmrDynamicInputs *i, double dt,
                       double fk, CfmmrDynamicOutputs *o, char *err, size_t nerr);
#endif

#ifdef CFMMR_FUSION_H
/* cfmmr_fusion.c: the parameter checks; the constants and the EKF at rest at
 * (x0, y0, phi0); z_RPS; the positive-definite test; the fusion with the neighbour
 * at the other end of one segment (this axle its front end when own_is_front;
 * mv = R_model's variances); the EKF step and its finiteness check. */
int cfmmr_fusion_validate_(const CfmmrFusionParams *p, char *err, size_t nerr);
void cfmmr_fusion_setup_(const CfmmrFusionParams *p, CfmmrFusionConstants *c,
                         CfmmrFusionEkf *ekf);
void cfmmr_fusion_rps_measure_(const CfmmrFusionConstants *c, double strain_noise,
                               const double *strains, double z[3], double cov[6]);
int cfmmr_fusion_sym3_is_pd_(const double P[6]);
int cfmmr_fusion_fuse_segment_(CfmmrFusionEkf *ekf, const CfmmrFusionParams *p,
                               const double mv[3], int own_is_front, const double z[3],
                               const double scov[6], const double xj[3], const double Pn[6],
                               double *omega, char *err, size_t nerr);
/* An inner axle anchored on a neighbour (naxle.py _anchored_pose): pose x_n (+) zeta
 * and covariance J_1 P_n J_1^T + J_2 R_zeta J_2^T into the EKF (zeta as in
 * fuse_segment_, own_is_front: this axle is the segment's front end). */
void cfmmr_fusion_anchor_(CfmmrFusionEkf *ekf, const double mv[3], int own_is_front,
                          const double z[3], const double scov[6], const double xn[3],
                          const double Pn[6]);
int cfmmr_fusion_ekf_step_(CfmmrFusionEkf *ekf, const CfmmrFusionParams *p,
                           const CfmmrFusionConstants *c, double dt, double theta_left,
                           double theta_right, char *err, size_t nerr);
int cfmmr_fusion_ekf_check_finite_(const CfmmrFusionEkf *ekf, char *err, size_t nerr);
#endif

#endif /* CFMMR_INTERNAL_H */
