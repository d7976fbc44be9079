/* forcehil SIL: see sil.h. Arithmetic mirrors the drive (floats, wire quantization) and
 * the Python plant (doubles, the same sums in the same order) so that SIL and lockstep
 * HIL give the same numbers. */
#define _POSIX_C_SOURCE 199309L

#include "sil.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "core_params.h"
#include "core_step.h"
#include "fh_err.h"
#include "params_table.h"

struct sil {
    struct core_config cfg;
    struct core_state core;
    int state;
    int latch_pending;
    int64_t pos_raw_ref;
    float force_cmd_n;
    const char *problem;
};

int sil_abi_version(void) { return SIL_ABI_VERSION; }

int sil_plant_size(void) { return (int)sizeof(struct sil_plant); }

struct sil *sil_create(void)
{
    struct sil *s = calloc(1, sizeof *s);
    if (s != NULL) {
        s->state = SIL_IDLE;
    }
    return s;
}

void sil_destroy(struct sil *s) { free(s); }

int sil_init(struct sil *s, const double *params, int n)
{
    if (s == NULL || params == NULL || n != PARAM_COUNT) {
        return FH_ERR_INVAL;
    }
    float v[PARAM_COUNT];
    for (int i = 0; i < PARAM_COUNT; i++) {
        v[i] = (float)params[i];  /* the drive keeps its parameters as floats */
    }
    core_config_from_params(v, &s->cfg);
    s->problem = core_config_problem(&s->cfg);
    const int err = core_init(&s->core, &s->cfg);
    sil_reset(s);
    return err;
}

const char *sil_problem(const struct sil *s) { return s == NULL ? "no instance" : s->problem; }

void sil_reset(struct sil *s)
{
    core_reset(&s->core);
    s->state = SIL_IDLE;
    s->latch_pending = 0;
    s->pos_raw_ref = 0;
    s->force_cmd_n = 0.0f;
}

int sil_state(const struct sil *s) { return s->state; }

void sil_command(struct sil *s, int mode, int clear_fault, int32_t force_raw)
{
    if (s->state == SIL_FAULT) {
        if (clear_fault) {
            s->state = SIL_IDLE;
        }
        return;
    }
    if (mode == 0) {
        if (s->state == SIL_ENABLED) {
            s->state = SIL_IDLE;
        }
        return;
    }
    s->force_cmd_n = (float)force_raw * 1e-06f;  /* COMMAND.force_cmd_n decode */
    if (s->state == SIL_IDLE) {
        core_reset(&s->core);
        s->latch_pending = 1;
        s->state = SIL_ENABLED;
    }
}

static uint64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static float clampf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }

int32_t sil_sensor(struct sil *s, int64_t pos_raw, float *telem)
{
    float i = 0.0f, exec_us = 0.0f;
    const int on = s->state == SIL_ENABLED;
    if (on) {
        if (s->latch_pending) {
            s->pos_raw_ref = pos_raw;
            s->latch_pending = 0;
        }
        const uint64_t t0 = now_ns();
        const float x_m = (float)(pos_raw - s->pos_raw_ref) * 1e-11f;  /* SENSOR.pos_m */
        i = core_step(&s->core, x_m, s->force_cmd_n);
        exec_us = (float)(now_ns() - t0) * 1e-3f;
        if (!isfinite(i) || !isfinite(s->core.rfob.force_hat_n) ||
            !isfinite(s->core.dob.dist_hat_n)) {
            s->state = SIL_FAULT;  /* NUMERIC: the drive sends 0 */
            i = 0.0f;
        }
    }
    if (telem != NULL) {
        const int en = s->state == SIL_ENABLED;
        telem[0] = en ? s->core.rfob.force_hat_n : 0.0f;
        telem[1] = en ? s->core.dob.dist_hat_n : 0.0f;
        telem[2] = en ? s->core.fc.acc_ref_m_per_s2 : 0.0f;
        telem[3] = exec_us;
    }
    return (int32_t)roundf(clampf(i, -214.748f, 214.748f) / 1e-07f);  /* ACTUATION encode */
}

/* The guard of plant_emulator.physics.Plant._guard: >= 0 while the mode holds. */
static double guard(const struct sil_plant *p, int contact, const double z[4])
{
    if (contact) {
        return p->stiffness * (z[0] - p->contact_pos_m) + p->damping * z[1] + 1e-15;
    }
    return z[3] - (z[0] - p->contact_pos_m) + 1e-15;
}

int sil_run_block(struct sil *s, struct sil_plant *p, int n, double *out, int cap, int k0,
                  int32_t *pending_iref_raw)
{
    double *c[SIL_NCOLS];
    for (int j = 0; j < SIL_NCOLS; j++) {
        c[j] = out + (size_t)j * (size_t)cap + (size_t)k0;
    }
    const double r = p->encoder_resolution_m, lim = p->current_limit_a;
    float tel[4];
    for (int k = 0; k < n; k++) {
        /* encoder and SENSOR as the Python plant quantizes them (round half to even) */
        const double enc = nearbyint(p->pos_m / r) * r;
        const int64_t raw = (int64_t)nearbyint(enc / 1e-11);
        const int32_t iraw = sil_sensor(s, raw, tel);
        const double iref = (double)iraw * 1e-07;
        c[SIL_ENC][k] = enc;
        c[SIL_IREF][k] = iref;
        c[SIL_FHAT][k] = tel[0];
        c[SIL_DHAT][k] = tel[1];
        c[SIL_AREF][k] = tel[2];
        c[SIL_EXEC_US][k] = tel[3];
        c[SIL_STATE][k] = (double)s->state;
        const double u = iref < -lim ? -lim : (iref > lim ? lim : iref);
        const double z[6] = {p->pos_m, p->vel_m_per_s, p->current_a, p->deflection_m, u, 1.0};
        const int m = p->in_contact != 0;
        double nx[4];
        for (int i = 0; i < 4; i++) {
            const double *row = p->phi[m][i];
            nx[i] = row[0] * z[0] + row[1] * z[1] + row[2] * z[2] + row[3] * z[3] +
                    row[4] * z[4] + row[5] * z[5];
        }
        if (guard(p, m, nx) < 0.0 || !(nx[0] >= p->stroke_min_m && nx[0] <= p->stroke_max_m)) {
            *pending_iref_raw = iraw;
            return k;
        }
        p->pos_m = nx[0];
        p->vel_m_per_s = nx[1];
        p->current_a = nx[2];
        p->deflection_m = m ? nx[0] - p->contact_pos_m : nx[3];
        double f = 0.0;
        if (m) {
            f = p->stiffness * p->deflection_m + p->damping * p->vel_m_per_s;
            f = f > 0.0 ? f : 0.0;
        }
        c[SIL_POS][k] = p->pos_m;
        c[SIL_VEL][k] = p->vel_m_per_s;
        c[SIL_CUR][k] = p->current_a;
        c[SIL_FTRUE][k] = f;
        c[SIL_CONTACT][k] = (double)m;
    }
    return n;
}
