/* cfmmr_naxle_fusion.c - S of one axle of an N-axle chain: an RPS per adjacent
 * segment; an end axle fuses with its neighbour (covariance intersection), an inner
 * axle is anchored on its rear neighbour with the composed pose's covariance
 * (docs/naxle.md 7). Python twin: components/fusion/naxle.py (NaxleSensorFusion);
 * the blocks are cfmmr_fusion.c's (cfmmr_internal.h), in the same order
 * (tests/components/test_native_naxle.py). */
#include "cfmmr_naxle_fusion.h"
#include "cfmmr_internal.h"

#include <string.h>

#define MAXG CFMMR_FUSION_MAX_GAUGES
#define FRONT 0     /* index of the front segment / neighbour */
#define REAR 1      /* index of the rear segment / neighbour */

static int has_side(int role, int side)
{
    return side == FRONT ? role != CFMMR_ROLE_FRONT : role != CFMMR_ROLE_REAR;
}

static int validate(const CfmmrNaxleFusionParams *p, char *err, size_t nerr)
{
    CfmmrFusionParams s;
    if (p->role != CFMMR_ROLE_FRONT && p->role != CFMMR_ROLE_INNER && p->role != CFMMR_ROLE_REAR)
        return cfmmr_fail(err, nerr, CFMMR_ERR_PARAM,
                          "parameter role must be front (%d), inner (%d) or rear (%d), got %d",
                          CFMMR_ROLE_FRONT, CFMMR_ROLE_INNER, CFMMR_ROLE_REAR, p->role);
    s = p->s;
    s.axle = p->role == CFMMR_ROLE_REAR ? 2 : 1;
    return cfmmr_fusion_validate_(&s, err, nerr);
}

/* The EKF's outputs and each present side's z_RPS (angle wrapped) and CI weight. */
static void make_outputs(const CfmmrFusionEkf *k, int role, const double rps[2][3],
                         const double omega[2], CfmmrNaxleFusionOutputs *o)
{
    double phi = cfmmr_wrap_angle(k->x[2]);
    memset(o, 0, sizeof *o);
    o->x_s = k->x[0]; o->y_s = k->x[1]; o->phi_s = phi; o->v_s = k->x[3]; o->omega_s = k->x[4];
    o->ekf_x = k->x[0]; o->ekf_y = k->x[1]; o->ekf_phi = phi;
    o->ekf_P11 = k->P[0]; o->ekf_P12 = k->P[1]; o->ekf_P13 = k->P[2];
    o->ekf_P22 = k->P[5]; o->ekf_P23 = k->P[6]; o->ekf_P33 = k->P[9];
    if (has_side(role, FRONT)) {
        o->front_rps_x = rps[FRONT][0]; o->front_rps_y = rps[FRONT][1];
        o->front_rps_phi = cfmmr_wrap_angle(rps[FRONT][2]); o->front_ci_omega = omega[FRONT];
    }
    if (has_side(role, REAR)) {
        o->rear_rps_x = rps[REAR][0]; o->rear_rps_y = rps[REAR][1];
        o->rear_rps_phi = cfmmr_wrap_angle(rps[REAR][2]); o->rear_ci_omega = omega[REAR];
    }
}

static int check_outputs(const CfmmrNaxleFusionOutputs *o, int role, char *err, size_t nerr)
{
    static const char *const names[14] = {
        "x_s", "y_s", "phi_s", "v_s", "omega_s", "ekf_x", "ekf_y", "ekf_phi", "ekf_P11",
        "ekf_P12", "ekf_P13", "ekf_P22", "ekf_P23", "ekf_P33"};
    static const char *const front[4] = {"front_rps_x", "front_rps_y", "front_rps_phi",
                                         "front_ci_omega"};
    static const char *const rear[4] = {"rear_rps_x", "rear_rps_y", "rear_rps_phi",
                                        "rear_ci_omega"};
    const double v[14] = {o->x_s, o->y_s, o->phi_s, o->v_s, o->omega_s, o->ekf_x, o->ekf_y,
                          o->ekf_phi, o->ekf_P11, o->ekf_P12, o->ekf_P13, o->ekf_P22,
                          o->ekf_P23, o->ekf_P33};
    const double f[4] = {o->front_rps_x, o->front_rps_y, o->front_rps_phi, o->front_ci_omega};
    const double r[4] = {o->rear_rps_x, o->rear_rps_y, o->rear_rps_phi, o->rear_ci_omega};
    int rc;
    if ((rc = cfmmr_check_results(names, v, 14, err, nerr)) != CFMMR_OK)
        return rc;
    if (has_side(role, FRONT) && (rc = cfmmr_check_results(front, f, 4, err, nerr)))
        return rc;
    if (has_side(role, REAR) && (rc = cfmmr_check_results(rear, r, 4, err, nerr)))
        return rc;
    return CFMMR_OK;
}

int cfmmr_naxle_fusion_init(CfmmrNaxleFusionState *s, const CfmmrNaxleFusionParams *p,
                            char *err, size_t nerr)
{
    double zero[MAXG], rps[2][3], cov[6], omega[2] = {1.0, 1.0};
    int rc = validate(p, err, nerr);
    if (rc != CFMMR_OK)
        return rc;
    memset(s, 0, sizeof *s);
    cfmmr_fusion_setup_(&p->s, &s->c, &s->ekf);
    memset(zero, 0, sizeof zero);
    cfmmr_fusion_rps_measure_(&s->c, p->s.strain_noise, zero, rps[FRONT], cov);
    memcpy(rps[REAR], rps[FRONT], sizeof rps[FRONT]);
    make_outputs(&s->ekf, p->role, (const double (*)[3])rps, omega, &s->out);
    return CFMMR_OK;
}

/* The first g strains of each present segment, then each present neighbour. */
static int check_inputs(const CfmmrNaxleFusionInputs *in, int role, int g, char *err,
                        size_t nerr)
{
    static const char *const enc[2] = {"theta_left", "theta_right"};
    static const char *const strain[2][MAXG] = {
        {"front_strain1", "front_strain2", "front_strain3", "front_strain4", "front_strain5",
         "front_strain6", "front_strain7", "front_strain8"},
        {"rear_strain1", "rear_strain2", "rear_strain3", "rear_strain4", "rear_strain5",
         "rear_strain6", "rear_strain7", "rear_strain8"}};
    static const char *const nb[2][9] = {
        {"front_x", "front_y", "front_phi", "front_P11", "front_P12", "front_P13", "front_P22",
         "front_P23", "front_P33"},
        {"rear_x", "rear_y", "rear_phi", "rear_P11", "rear_P12", "rear_P13", "rear_P22",
         "rear_P23", "rear_P33"}};
    const double e[2] = {in->theta_left, in->theta_right};
    const double n[2][9] = {
        {in->front_x, in->front_y, in->front_phi, in->front_P11, in->front_P12, in->front_P13,
         in->front_P22, in->front_P23, in->front_P33},
        {in->rear_x, in->rear_y, in->rear_phi, in->rear_P11, in->rear_P12, in->rear_P13,
         in->rear_P22, in->rear_P23, in->rear_P33}};
    const double *strains[2];
    int rc, side;
    strains[FRONT] = in->front_strain;
    strains[REAR] = in->rear_strain;
    if ((rc = cfmmr_check_inputs(enc, e, 2, err, nerr)) != CFMMR_OK)
        return rc;
    for (side = FRONT; side <= REAR; ++side)
        if (has_side(role, side) &&
            (rc = cfmmr_check_inputs(strain[side], strains[side], (size_t)g, err, nerr)))
            return rc;
    for (side = FRONT; side <= REAR; ++side)
        if (has_side(role, side) && (rc = cfmmr_check_inputs(nb[side], n[side], 9, err, nerr)))
            return rc;
    return CFMMR_OK;
}

int cfmmr_naxle_fusion_step(CfmmrNaxleFusionState *s, const CfmmrNaxleFusionParams *p,
                            const CfmmrNaxleFusionInputs *in, double dt,
                            CfmmrNaxleFusionOutputs *out, char *err, size_t nerr)
{
    CfmmrNaxleFusionState t;
    const CfmmrFusionParams *sp = &p->s;
    double rps[2][3], cov[2][6], omega[2] = {1.0, 1.0};
    const double *strains[2];
    int rc, side;
    if ((rc = cfmmr_check_dt(dt, err, nerr)) ||
        (rc = check_inputs(in, p->role, s->c.n_gauges, err, nerr)))
        return rc;
    strains[FRONT] = in->front_strain;
    strains[REAR] = in->rear_strain;
    t = *s;                       /* work on a copy: a refused step leaves s as it was */
    t.in = *in;
    memset(rps, 0, sizeof rps);
    memset(cov, 0, sizeof cov);
    for (side = FRONT; side <= REAR; ++side)                              /* 6.2, eq. 21 */
        if (has_side(p->role, side))
            cfmmr_fusion_rps_measure_(&t.c, sp->strain_noise, strains[side], rps[side],
                                      cov[side]);
    if (sp->cooperative && t.has_rps_prev) {                              /* 6.3 */
        const double xn[2][3] = {{in->front_x, in->front_y, in->front_phi},
                                 {in->rear_x, in->rear_y, in->rear_phi}};
        const double Pn[2][6] = {
            {in->front_P11, in->front_P12, in->front_P13, in->front_P22, in->front_P23,
             in->front_P33},
            {in->rear_P11, in->rear_P12, in->rear_P13, in->rear_P22, in->rear_P23,
             in->rear_P33}};
        /* an inner axle: anchored on the rear neighbour, else the front one (naxle.py) */
        for (side = REAR; p->role == CFMMR_ROLE_INNER && side >= FRONT; --side)
            if (cfmmr_fusion_sym3_is_pd_(Pn[side])) {
                cfmmr_fusion_anchor_(&t.ekf, t.c.rps_model_variance, side == REAR,
                                     t.rps_prev[side], t.rps_prev_cov[side], xn[side],
                                     Pn[side]);
                omega[side] = 0.0;
                break;
            }
        for (side = FRONT; p->role != CFMMR_ROLE_INNER && side <= REAR; ++side) {
            if (!has_side(p->role, side))
                continue;
            /* an end axle is the rear end of its front segment, the front end of its rear one */
            if (cfmmr_fusion_sym3_is_pd_(Pn[side]) &&
                (rc = cfmmr_fusion_fuse_segment_(&t.ekf, sp, t.c.rps_model_variance,
                                                 side == REAR, t.rps_prev[side],
                                                 t.rps_prev_cov[side], xn[side], Pn[side],
                                                 &omega[side],
                                                 err, nerr)) != CFMMR_OK)
                return rc;
        }
    }
    t.has_rps_prev = 1;
    memcpy(t.rps_prev, rps, sizeof rps);
    memcpy(t.rps_prev_cov, cov, sizeof cov);
    if ((rc = cfmmr_fusion_ekf_step_(&t.ekf, sp, &t.c, dt, in->theta_left, in->theta_right, err,
                                     nerr)))
        return rc;                                                        /* 6.1 */
    make_outputs(&t.ekf, p->role, (const double (*)[3])rps, omega, &t.out);
    if ((rc = check_outputs(&t.out, p->role, err, nerr)) ||
        (rc = cfmmr_fusion_ekf_check_finite_(&t.ekf, err, nerr)))
        return rc;
    t.k += 1.0;
    *s = t;
    if (out != NULL)
        *out = t.out;
    return CFMMR_OK;
}

void cfmmr_naxle_fusion_outputs(const CfmmrNaxleFusionState *s, CfmmrNaxleFusionOutputs *out)
{
    *out = s->out;
}
