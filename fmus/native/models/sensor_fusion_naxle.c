/* SensorFusion_Naxle: the FMU's variables onto the C core of tier S for one axle
 * of an N-axle chain (components/c/cfmmr_naxle_fusion.h). The variable table is
 * generated (model_variables.h, fmus/cgen.py); this file parses role,
 * gauge_positions and ci_form and calls the core. */
#include <stdio.h>
#include <string.h>

#include "model_variables.h"

int model_initialize(ModelData *m, char *msg, size_t nmsg)
{
    const char *role = m->strings[CF_STR_ROLE], *ci_form = m->strings[CF_STR_CI_FORM];
    m->core = m->params;
    m->core.role = cfmmr_naxle_role_of(role);
    if (m->core.role < 0) {
        snprintf(msg, nmsg, "parameter role must be front, inner or rear, got '%s'", role);
        return 1;
    }
    if (cfmmr_fusion_parse_gauge_positions(m->strings[CF_STR_GAUGE_POSITIONS], &m->core.s, msg, nmsg) != CFMMR_OK)
        return 1;
    /* one station per strain input of each segment (as the two-axle FMU) */
    if (m->core.s.n_gauges != CF_N_STRAIN_INPUTS) {
        snprintf(msg, nmsg, "parameter gauge_positions has %d stations, but %s has %d strain inputs per "
                 "segment (<side>_strain1..%d): give one station per strain input", m->core.s.n_gauges,
                 MODEL_IDENTIFIER, CF_N_STRAIN_INPUTS, CF_N_STRAIN_INPUTS);
        return 1;
    }
    if (strcmp(ci_form, "relative") == 0) {
        m->core.s.ci_form = CFMMR_CI_RELATIVE;
    } else if (strcmp(ci_form, "absolute") == 0) {
        m->core.s.ci_form = CFMMR_CI_ABSOLUTE;
    } else {
        snprintf(msg, nmsg, "parameter ci_form must be relative or absolute, got '%s'", ci_form);
        return 1;
    }
    return cfmmr_naxle_fusion_init(&m->state, &m->core, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_step(ModelData *m, double h, char *msg, size_t nmsg)
{
    return cfmmr_naxle_fusion_step(&m->state, &m->core, &m->inputs, h, NULL, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_check_state(const ModelData *restored, const ModelData *fresh, char *msg, size_t nmsg)
{
    /* the constants (gauge count, fit size, matrices) index the core's arrays:
     * a restored state must carry exactly the ones its parameters give */
    if (memcmp(&restored->state.c, &fresh->state.c, sizeof restored->state.c) != 0) {
        snprintf(msg, nmsg, "FMU state: the fusion constants do not belong to its parameters");
        return 1;
    }
    return 0;
}
