#include "core_params.h"

void core_config_from_params(const float values[PARAM_COUNT], struct core_config *out)
{
    const float *v = values;
    *out = (struct core_config){
        .period_s = v[PARAM_PERIOD_S],
        .kt_dob_n_per_a = v[PARAM_KT_DOB_N_PER_A],
        .mass_dob_kg = v[PARAM_MASS_DOB_KG],
        .kt_rfob_n_per_a = v[PARAM_KT_RFOB_N_PER_A],
        .mass_rfob_kg = v[PARAM_MASS_RFOB_KG],
        .g_dob_rad_per_s = v[PARAM_G_DOB_RAD_PER_S],
        .g_rfob_rad_per_s = v[PARAM_G_RFOB_RAD_PER_S],
        .force_gain_per_kg = v[PARAM_FORCE_GAIN_PER_KG],
        .lead_enabled = v[PARAM_LEAD_ENABLED] != 0.0f,
        .lead_gain = v[PARAM_LEAD_GAIN],
        .lead_corner_rad_per_s = v[PARAM_LEAD_CORNER_RAD_PER_S],
        .i_max_a = v[PARAM_I_MAX_A],
    };
}
