/* cfmmr_naxle.h - the cores of an N-axle chain, 2 <= N <= CFMMR_MAX_AXLES
 * (docs/naxle.md): K for N axles (the cascade onto one constant-curvature arc),
 * and D and S of one axle with a role (front, inner, rear) and its one or two
 * neighbours. Python twins: components/kinematic/ (KinematicController with
 * n_axles), components/dynamic_naxle.py (NaxleDynamicController),
 * components/fusion/naxle.py (NaxleSensorFusion).
 *
 * This header: the axle count and the roles. The cores: cfmmr_naxle_kinematic.h,
 * cfmmr_naxle_dynamic.h, cfmmr_naxle_fusion.h (each with its .c twin).
 *
 * Beside the two-axle cores, whose API and structs (the native FMUs' contract)
 * are unchanged: each N-axle Params embeds the two-axle Params of its tier, and
 * for two axles the N-axle cores run the two-axle blocks themselves
 * (cfmmr_internal.h). Same shape as every core (cfmmr_common.h): Params, Inputs,
 * Outputs, a pointer-free State; init, step, outputs; no heap.
 *
 * Axles are numbered 1 (front) .. N (rear), index j - 1 in the axle[] arrays;
 * segment j joins axle j (its front end) to axle j + 1 (its rear end).
 */
#ifndef CFMMR_NAXLE_H
#define CFMMR_NAXLE_H

#include <string.h>

#include "cfmmr_common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CFMMR_MAX_AXLES 8       /* the most axles the architecture is built for */
#define CFMMR_ROLE_FRONT 0      /* axle 1: a rear neighbour only */
#define CFMMR_ROLE_INNER 1      /* axles 2 .. N - 1: a front and a rear neighbour */
#define CFMMR_ROLE_REAR 2       /* axle N: a front neighbour only */

/* The role a name gives ("front", "inner", "rear": components/roles.py ROLES),
 * or -1 for any other text (the N-axle FMUs' String parameter role). */
static inline int cfmmr_naxle_role_of(const char *name)
{
    return strcmp(name, "front") == 0 ? CFMMR_ROLE_FRONT
         : strcmp(name, "inner") == 0 ? CFMMR_ROLE_INNER
         : strcmp(name, "rear") == 0 ? CFMMR_ROLE_REAR : -1;
}

#ifdef __cplusplus
}
#endif

#endif /* CFMMR_NAXLE_H */
