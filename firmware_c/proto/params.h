/*
 * forcehil proto: a parameter set over the generated table (gen/params_table), set by
 * name with range checks, and a parser for `name = value` parameter files.
 */
#ifndef FH_PARAMS_H
#define FH_PARAMS_H

#include <stddef.h>

#include "params_table.h"

struct param_set {
    float values[PARAM_COUNT];
};

/** Fill with the table defaults. */
void params_defaults(struct param_set *ps);

/**
 * @retval 0 *id set
 * @retval FH_ERR_INVAL NULL argument
 * @retval FH_ERR_UNKNOWN_KEY no parameter of that name
 */
int params_find(const char *name, enum param_id *id);

/**
 * Set one value after checking it.
 * @retval 0 set
 * @retval FH_ERR_INVAL NULL set or id out of range
 * @retval FH_ERR_RANGE not finite or outside [min, max]
 * @retval FH_ERR_NOT_WHOLE an int parameter given a fractional value
 */
int params_set(struct param_set *ps, enum param_id id, float value);

/**
 * Set by name from text (`3`, `1.5e-4`). On failure, msg (if not NULL) receives one
 * sentence naming the key and the problem, e.g. "g_dob_rad_per_s: 2e+06 is outside
 * [1, 100000]"; ps is unchanged.
 * @retval 0 set
 * @retval FH_ERR_INVAL NULL set, name or text
 * @retval FH_ERR_UNKNOWN_KEY no parameter of that name
 * @retval FH_ERR_PARSE text is not a number
 * @retval FH_ERR_RANGE outside [min, max]
 * @retval FH_ERR_NOT_WHOLE int parameter given a fraction
 */
int params_set_text(struct param_set *ps, const char *name, const char *text,
                    char *msg, size_t msg_len);

/**
 * Parse a parameter file held in memory: lines `name = value`, `#` comments (whole
 * line or trailing), blank lines; later lines override earlier ones. Values apply in
 * order; on the first bad line parsing stops, *err_line (if not NULL) is its 1-based
 * number and msg gets "line N: ..." naming the key and the problem.
 * @retval 0 all lines applied
 * @retval FH_ERR_INVAL NULL set or text
 * @retval FH_ERR_PARSE a line is not `name = value`, or the value is not a number
 * @retval FH_ERR_UNKNOWN_KEY, FH_ERR_RANGE, FH_ERR_NOT_WHOLE as params_set_text()
 */
int params_parse(struct param_set *ps, const char *text, size_t len,
                 char *msg, size_t msg_len, unsigned *err_line);

#endif
