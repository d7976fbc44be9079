#include "params.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fh_err.h"

#define PARAMS_LINE_MAX 256u

void params_defaults(struct param_set *ps)
{
    for (unsigned i = 0; i < PARAM_COUNT; i++) {
        ps->values[i] = param_table[i].def;
    }
}

int params_find(const char *name, enum param_id *id)
{
    if (name == NULL || id == NULL) {
        return FH_ERR_INVAL;
    }
    for (unsigned i = 0; i < PARAM_COUNT; i++) {
        if (strcmp(param_table[i].name, name) == 0) {
            *id = (enum param_id)i;
            return FH_OK;
        }
    }
    return FH_ERR_UNKNOWN_KEY;
}

int params_set(struct param_set *ps, enum param_id id, float value)
{
    if (ps == NULL || (unsigned)id >= PARAM_COUNT) {
        return FH_ERR_INVAL;
    }
    const struct param_def *d = &param_table[id];
    if (!isfinite(value) || value < d->min || value > d->max) {
        return FH_ERR_RANGE;
    }
    if (d->kind == PARAM_KIND_INT && floorf(value) != value) {
        return FH_ERR_NOT_WHOLE;
    }
    ps->values[id] = value;
    return FH_OK;
}

static void put_msg(char *msg, size_t msg_len, const char *fmt, ...)
{
    if (msg == NULL || msg_len == 0u) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    (void)vsnprintf(msg, msg_len, fmt, ap);
    va_end(ap);
}

int params_set_text(struct param_set *ps, const char *name, const char *text,
                    char *msg, size_t msg_len)
{
    if (ps == NULL || name == NULL || text == NULL) {
        return FH_ERR_INVAL;
    }
    enum param_id id;
    int err = params_find(name, &id);
    if (err != FH_OK) {
        put_msg(msg, msg_len, "unknown parameter '%s'", name);
        return err;
    }
    char *end = NULL;
    const double v = strtod(text, &end);
    if (end == text || *end != '\0') {
        put_msg(msg, msg_len, "%s: '%s' is not a number", name, text);
        return FH_ERR_PARSE;
    }
    const struct param_def *d = &param_table[id];
    /* Range check in double, so that 1e300 does not become inf and pass as "not finite". */
    if (!isfinite(v) || v < (double)d->min || v > (double)d->max) {
        put_msg(msg, msg_len, "%s: %g is outside [%g, %g]", name, v, (double)d->min,
                (double)d->max);
        return FH_ERR_RANGE;
    }
    if (d->kind == PARAM_KIND_INT && floor(v) != v) {
        put_msg(msg, msg_len, "%s: %g is not a whole number", name, v);
        return FH_ERR_NOT_WHOLE;
    }
    err = params_set(ps, id, (float)v);
    if (err != FH_OK) {
        /* float rounding at the very edge of the range */
        put_msg(msg, msg_len, "%s: %g is outside [%g, %g]", name, v, (double)d->min,
                (double)d->max);
    }
    return err;
}

static const char *skip_space(const char *p, const char *end)
{
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) {
        p++;
    }
    return p;
}

static const char *trim_end(const char *begin, const char *end)
{
    while (end > begin && (end[-1] == ' ' || end[-1] == '\t' || end[-1] == '\r')) {
        end--;
    }
    return end;
}

static int parse_line(struct param_set *ps, const char *p, const char *end,
                      char *msg, size_t msg_len)
{
    const char *hash = memchr(p, '#', (size_t)(end - p));
    if (hash != NULL) {
        end = hash;
    }
    p = skip_space(p, end);
    end = trim_end(p, end);
    if (p == end) {
        return FH_OK;
    }
    const char *eq = memchr(p, '=', (size_t)(end - p));
    if (eq == NULL) {
        put_msg(msg, msg_len, "expected 'name = value'");
        return FH_ERR_PARSE;
    }
    const char *key_end = trim_end(p, eq);
    const char *val = skip_space(eq + 1, end);
    char key[PARAMS_LINE_MAX];
    char value[PARAMS_LINE_MAX];
    const size_t key_len = (size_t)(key_end - p);
    const size_t val_len = (size_t)(end - val);
    if (key_len == 0u || key_len >= sizeof key || val_len >= sizeof value) {
        put_msg(msg, msg_len, "%s", key_len == 0u ? "expected 'name = value' (no name)"
                                                  : "line too long");
        return FH_ERR_PARSE;
    }
    memcpy(key, p, key_len);
    key[key_len] = '\0';
    memcpy(value, val, val_len);
    value[val_len] = '\0';
    if (val_len == 0u) {
        put_msg(msg, msg_len, "%s: no value", key);
        return FH_ERR_PARSE;
    }
    return params_set_text(ps, key, value, msg, msg_len);
}

int params_parse(struct param_set *ps, const char *text, size_t len,
                 char *msg, size_t msg_len, unsigned *err_line)
{
    if (ps == NULL || text == NULL) {
        return FH_ERR_INVAL;
    }
    const char *p = text;
    const char *end = text + len;
    unsigned line = 0;
    while (p < end) {
        line++;
        const char *nl = memchr(p, '\n', (size_t)(end - p));
        const char *line_end = nl != NULL ? nl : end;
        char detail[192];
        detail[0] = '\0';
        const int err = parse_line(ps, p, line_end, detail, sizeof detail);
        if (err != FH_OK) {
            if (err_line != NULL) {
                *err_line = line;
            }
            if (msg != NULL && msg_len > 0u) {
                (void)snprintf(msg, msg_len, "line %u: %s", line, detail);
            }
            return err;
        }
        p = nl != NULL ? nl + 1 : end;
    }
    return FH_OK;
}
