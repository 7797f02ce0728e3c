/* DynamicController_Naxle: the FMU's variables onto the C core of tier D for one
 * axle of an N-axle chain (components/c/cfmmr_naxle_dynamic.h). The variable
 * table is generated (model_variables.h, fmus/cgen.py); this file parses role and
 * frame_model, resolves m_hat = I_hat = 0 to the role's module, and calls the core. */
#include <stdio.h>
#include <string.h>

#include "model_variables.h"

int model_initialize(ModelData *m, char *msg, size_t nmsg)
{
    const char *role = m->strings[CF_STR_ROLE], *frame_model = m->strings[CF_STR_FRAME_MODEL];
    m->core = m->params;
    m->core.role = cfmmr_naxle_role_of(role);
    if (m->core.role < 0) {
        snprintf(msg, nmsg, "parameter role must be front, inner or rear, got '%s'", role);
        return 1;
    }
    if (strcmp(frame_model, "fast") == 0) {
        m->core.d.frame_model = CFMMR_FRAME_MODEL_FAST;
    } else if (strcmp(frame_model, "elastica") == 0) {
        snprintf(msg, nmsg, "parameter frame_model = 'elastica' is not in the native %s (the elastica "
                            "shooting reference is Python only): use fast", MODEL_IDENTIFIER);
        return 1;
    } else {
        snprintf(msg, nmsg, "parameter frame_model must be fast or elastica, got '%s'", frame_model);
        return 1;
    }
    /* 0 = "not given" (description.py omit_if): the Python core's default, the
     * rear module's for the rear role and the front module's otherwise */
    if (m->core.d.m_hat == 0.0)
        m->core.d.m_hat = m->core.role == CFMMR_ROLE_REAR ? CF_AXLE2_MASS : CF_AXLE1_MASS;
    if (m->core.d.I_hat == 0.0)
        m->core.d.I_hat = m->core.role == CFMMR_ROLE_REAR ? CF_AXLE2_INERTIA : CF_AXLE1_INERTIA;
    return cfmmr_naxle_dynamic_init(&m->state, &m->core, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_step(ModelData *m, double h, char *msg, size_t nmsg)
{
    return cfmmr_naxle_dynamic_step(&m->state, &m->core, &m->inputs, h, NULL, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_check_state(const ModelData *restored, const ModelData *fresh, char *msg, size_t nmsg)
{
    /* D's state is the held inputs and outputs: numbers only */
    (void)restored; (void)fresh; (void)msg; (void)nmsg;
    return 0;
}
