/*
 * forcehil software-in-the-loop: the control core behind a tiny C ABI for ctypes.
 *
 * The drive's per-tick behaviour that the control result depends on is mirrored here
 * (enable latches the position and resets the core, disable and faults send 0, the wire
 * quantization of COMMAND, SENSOR and ACTUATION); CAN, watchdogs and STATUS are not.
 * sil_run_block also steps the plant (its exact discretization, the Phi matrices computed
 * by plant_emulator.physics) so that a run costs one C call per block of ticks.
 */
#ifndef FH_SIL_H
#define FH_SIL_H

#include <stdint.h>

#define SIL_ABI_VERSION 2

/* Columns of the output array of sil_run_block (column c of tick k at out[c * cap + k]);
 * SIL_STATE is the drive state its ACTUATION of that tick carried. */
enum sil_col {
    SIL_POS = 0, SIL_ENC, SIL_VEL, SIL_CUR, SIL_IREF, SIL_FTRUE, SIL_CONTACT,
    SIL_FHAT, SIL_DHAT, SIL_AREF, SIL_EXEC_US, SIL_STATE, SIL_NCOLS
};

/* Drive states as in STATUS. */
enum { SIL_IDLE = 1, SIL_ENABLED = 2, SIL_FAULT = 3 };

/* The plant as plant_emulator.physics.Plant holds it; state in and out of each block. */
struct sil_plant {
    double phi[2][4][6];   /* rows x, v, i, y of expm(A Ts), [0] free, [1] in contact */
    double pos_m, vel_m_per_s, current_a, deflection_m;
    int32_t in_contact;
    int32_t stroke_violation;  /* kept by the caller: stroke ends go to its plant */
    double contact_pos_m, stiffness, damping, current_limit_a, encoder_resolution_m;
    double stroke_min_m, stroke_max_m;
};

struct sil;

int sil_abi_version(void);
/* Size of struct sil_plant, so Python can check its ctypes mirror. */
int sil_plant_size(void);

struct sil *sil_create(void);
void sil_destroy(struct sil *s);

/**
 * Parameters in protocols/params.toml order (n values).
 * @return 0, or a negative fh_err; sil_problem() names the parameter.
 */
int sil_init(struct sil *s, const double *params, int n);
const char *sil_problem(const struct sil *s);

/** Back to IDLE, filters zeroed. */
void sil_reset(struct sil *s);

/** COMMAND as the drive handles it; force_raw is the frame's raw 1 uN count. */
void sil_command(struct sil *s, int mode, int clear_fault, int32_t force_raw);

int sil_state(const struct sil *s);

/**
 * One SENSOR: pos_raw in 10 pm counts. Returns the ACTUATION's raw 0.1 uA count;
 * telem (may be NULL) gets force_hat_n, dist_hat_n, acc_ref_m_per_s2, exec_time_us.
 */
int32_t sil_sensor(struct sil *s, int64_t pos_raw, float *telem);

/**
 * Step plant and drive for up to n ticks, writing tick k0 + j to column offsets k0 + j.
 * Stops early, before stepping the plant, at a tick whose step would change the contact
 * mode or leave the stroke (the caller steps that one: the exact event location, the
 * hard stop), with the drive's columns of that tick already written.
 * @return ticks completed; *pending_iref_raw gets the ACTUATION raw of the tick not
 *         stepped when the return is < n and the plant is left to the caller.
 */
int sil_run_block(struct sil *s, struct sil_plant *p, int n, double *out, int cap, int k0,
                  int32_t *pending_iref_raw);

#endif
