/* The drive's parameter table (protocols/params.toml) mapped onto the control core's
 * configuration: one place, used by the drive and by the SIL library. */
#ifndef FORCEHIL_CORE_PARAMS_H
#define FORCEHIL_CORE_PARAMS_H

#include "core_step.h"
#include "params_table.h"

/** Fill ``out`` from parameter values in table order (PARAM_* indexes). */
void core_config_from_params(const float values[PARAM_COUNT], struct core_config *out);

#endif
