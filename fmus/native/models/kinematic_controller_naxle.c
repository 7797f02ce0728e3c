/* KinematicController_<N>axles: the FMU's variables onto the C core of tier K for
 * N axles (components/c/cfmmr_naxle_kinematic.h). The variable table is
 * generated (model_variables.h, fmus/cgen.py). KinematicController_<N>axles: N is
 * the build's CF_N_AXLES, set here so that nothing a host or an FMU state holds
 * can change it; KinematicController_Naxle (FMI 3.0): N is the structural
 * parameter n_axles, which the core checks (2 .. CFMMR_MAX_AXLES). */
#include "model_variables.h"

int model_initialize(ModelData *m, char *msg, size_t nmsg)
{
    m->core = m->params;
#ifdef CF_N_AXLES
    m->core.n_axles = CF_N_AXLES;   /* KinematicController_<N>axles; else the structural parameter */
#endif
    return cfmmr_naxle_kinematic_init(&m->state, &m->core, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_step(ModelData *m, double h, char *msg, size_t nmsg)
{
    return cfmmr_naxle_kinematic_step(&m->state, &m->core, &m->inputs, h, NULL, msg, nmsg) == CFMMR_OK ? 0 : 1;
}

int model_check_state(const ModelData *restored, const ModelData *fresh, char *msg, size_t nmsg)
{
    /* K's state is numbers only; n_axles (which bounds the axle loops) is
     * CF_N_AXLES in the core's parameters, which restore_state re-derives */
    (void)restored; (void)fresh; (void)msg; (void)nmsg;
    return 0;
}
