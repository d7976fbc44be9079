/*
 * lockstep_block: the lockstep tick loop's clean path in C, for plant_emulator.lockstep
 * (ctypes, libforcehil_lockstep.so). A host tool, not firmware.
 *
 * Per tick: encoder and SENSOR from the plant state, write it, read until ACTUATION of
 * that tick (counting every frame the socket takes in), step the plant. The arithmetic is
 * plant_emulator.physics.Plant.step's fast path term by term (doubles, the same sums in
 * the same order, built with -ffp-contract=off), and the wire layout (shifts, masks,
 * scales, the E2E CRC's byte) comes from the Python codec, so both paths give the same
 * bits. SENSOR gets its CRC (proto/e2e.c); an ACTUATION whose CRC fails is never applied:
 * it is counted (stale, bad_crc) and the wait goes on. A tick on which
 * the contact mode would change or the stroke would be left is handed back with its
 * ACTUATION: the Python plant locates the switch exactly.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <math.h>
#include <stdint.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "e2e.h"

#define LB_ABI_VERSION 3
#define LB_BATCH 8 /* frames taken in per read: the tick's ACTUATION and what queued before */

/* Keep in step with plant_emulator/lockstep_c.py (ctypes Structures). */
struct lb_plant {
    double pos_m, vel_m_per_s, current_a, deflection_m;
    int32_t in_contact;
    int32_t saturated_ticks; /* added to by the block */
    double free_c[10];       /* Plant._fast[0] */
    double contact_c[12];    /* Plant._fast[1] */
    double stiffness, damping, contact_pos_m, current_limit_a, encoder_resolution_m;
    double stroke_min_m, stroke_max_m;
};

struct lb_wire {
    int32_t fd;
    uint32_t sensor_id, act_id;
    uint32_t tick_mask, pos_shift, act_tick_mask, i_shift, i_len, state_shift;
    uint32_t sensor_crc_byte, act_crc_byte;
    uint64_t pos_mask, i_mask;
    double pos_scale, i_scale;
};

struct lb_cols { /* each of cap entries; the block fills [0, n) */
    double *pos_m, *enc_pos_m, *vel_m_per_s, *current_a, *i_ref_a, *force_true_n;
    uint8_t *in_contact;
    int64_t *latency_ns, *wall_ns;
    uint8_t *drive_state;
};

struct lb_result {
    int32_t ticks;        /* ticks done and recorded */
    int32_t status;       /* enum lb_status */
    int32_t err;          /* errno of LB_IO_ERROR; LB_BUS_STATE: class | data[1] << 16 */
    int32_t drive_state;  /* the last ACTUATION's state (held) */
    int64_t frames_tx, frames_rx, stale, bad_crc;
    double i_ref_a;       /* LB_HANDBACK: the ACTUATION of the tick handed back */
    int64_t latency_ns, wall_ns; /* LB_HANDBACK: that tick's */
};

enum lb_status { LB_DONE = 0, LB_HANDBACK = 1, LB_TIMEOUT = 2, LB_IO_ERROR = 3,
                 LB_BUS_STATE = 4 };

int lb_abi_version(void) { return LB_ABI_VERSION; }
int lb_sizes(int which)
{
    switch (which) {
    case 0: return (int)sizeof(struct lb_plant);
    case 1: return (int)sizeof(struct lb_wire);
    case 2: return (int)sizeof(struct lb_cols);
    case 3: return (int)sizeof(struct lb_result);
    default: return -1;
    }
}

static int64_t clock_ns(clockid_t id)
{
    struct timespec t;
    clock_gettime(id, &t);
    return (int64_t)t.tv_sec * 1000000000 + (int64_t)t.tv_nsec;
}

static uint64_t le64(const uint8_t *d)
{
    uint64_t w = 0;
    for (int i = 7; i >= 0; i--) {
        w = (w << 8) | d[i];
    }
    return w;
}

/* SENSOR out, then frames in until ACTUATION(want): 0, or an lb_status. */
static int tick_io(const struct lb_wire *w, uint64_t sensor_word, uint32_t want,
                   struct lb_result *r, uint64_t *act_word)
{
    struct can_frame out;
    memset(&out, 0, sizeof out);
    out.can_id = w->sensor_id;
    out.can_dlc = 8;
    for (int i = 0; i < 8; i++) {
        out.data[i] = (uint8_t)(sensor_word >> (8 * i));
    }
    out.data[w->sensor_crc_byte] = e2e_frame_crc(w->sensor_id, out.data, w->sensor_crc_byte);
    for (;;) {
        const ssize_t n = write(w->fd, &out, sizeof out);
        if (n == (ssize_t)sizeof out) {
            break;
        }
        if (n < 0 && errno == EINTR) {
            continue;
        }
        r->err = n < 0 ? errno : EIO;
        return LB_IO_ERROR;
    }
    r->frames_tx++;
    struct can_frame in[LB_BATCH];
    struct iovec iov[LB_BATCH];
    struct mmsghdr msgs[LB_BATCH];
    for (int i = 0; i < LB_BATCH; i++) {
        iov[i].iov_base = &in[i];
        iov[i].iov_len = sizeof in[i];
        memset(&msgs[i], 0, sizeof msgs[i]);
        msgs[i].msg_hdr.msg_iov = &iov[i];
        msgs[i].msg_hdr.msg_iovlen = 1;
    }
    int found = 0;
    while (!found) {
        /* blocks (SO_RCVTIMEO) for the first frame, then takes what is queued */
        const int n = recvmmsg(w->fd, msgs, LB_BATCH, MSG_WAITFORONE, NULL);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                return LB_TIMEOUT;
            }
            r->err = errno;
            return LB_IO_ERROR;
        }
        for (int i = 0; i < n; i++) {
            r->frames_rx++;
            const struct can_frame *f = &in[i];
            /* bus-off or error passive ends the run (protocols/errframes.py fatal_state) */
            if (f->can_id & CAN_ERR_FLAG) {
                const uint32_t cls = f->can_id & CAN_ERR_MASK;
                const uint8_t d1 = f->can_dlc > 1 ? f->data[1] : 0;
                if ((cls & CAN_ERR_BUSOFF) ||
                    ((cls & CAN_ERR_CRTL) &&
                     (d1 & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)))) {
                    r->err = (int32_t)((cls & 0xFFFFu) | ((uint32_t)d1 << 16));
                    return LB_BUS_STATE;
                }
                continue;
            }
            if (found || (f->can_id & CAN_SFF_MASK) != w->act_id || f->can_dlc != 8) {
                continue;
            }
            if (f->data[w->act_crc_byte] != e2e_frame_crc(w->act_id, f->data, w->act_crc_byte)) {
                r->stale++;
                r->bad_crc++;
                continue;
            }
            const uint64_t word = le64(f->data);
            if ((word & w->act_tick_mask) == want) {
                *act_word = word;
                found = 1;
            } else {
                r->stale++;
            }
        }
    }
    return 0;
}

int lb_run(const struct lb_wire *w, struct lb_plant *p, const struct lb_cols *c, int64_t k0,
           int n, struct lb_result *r)
{
    const double *fc = p->free_c, *cc = p->contact_c;
    const double K = p->stiffness, D = p->damping, C = p->contact_pos_m;
    const double lim = p->current_limit_a, er = p->encoder_resolution_m;
    const uint64_t i_sign = (uint64_t)1 << (w->i_len - 1u);
    r->ticks = 0;
    r->status = LB_DONE;
    for (int j = 0; j < n; j++) {
        const int64_t k = k0 + j;
        const int64_t wall = clock_ns(CLOCK_REALTIME);
        const double enc = nearbyint(p->pos_m / er) * er; /* Python round(): half to even */
        const int64_t raw_pos = (int64_t)nearbyint(enc / w->pos_scale);
        const uint64_t word = ((uint64_t)k & w->tick_mask) |
                              (((uint64_t)raw_pos & w->pos_mask) << w->pos_shift);
        const int64_t t0 = clock_ns(CLOCK_MONOTONIC);
        uint64_t aw = 0;
        const int st = tick_io(w, word, (uint32_t)((uint64_t)k & w->act_tick_mask), r, &aw);
        if (st != 0) {
            r->status = st;
            return r->ticks;
        }
        const int64_t lat = clock_ns(CLOCK_MONOTONIC) - t0;
        int64_t raw = (int64_t)((aw >> w->i_shift) & w->i_mask);
        if ((uint64_t)raw & i_sign) {
            raw -= (int64_t)((uint64_t)1 << w->i_len);
        }
        const double iref = (double)raw * w->i_scale;
        r->drive_state = (int32_t)((aw >> w->state_shift) & 0xFu);

        double u = iref;
        int sat = 0;
        if (iref > lim) {
            u = lim;
            sat = 1;
        } else if (iref < -lim) {
            u = -lim;
            sat = 1;
        }
        const double x = p->pos_m, v = p->vel_m_per_s, i = p->current_a;
        double xn, vn, in, yn, f = 0.0;
        int ok;
        if (p->in_contact) {
            xn = cc[0] * x + cc[1] * v + cc[2] * i + cc[3] * u + cc[4];
            vn = cc[5] * x + cc[6] * v + cc[7] * i + cc[8] * u + cc[9];
            const double g = K * (xn - C) + D * vn;
            ok = g + 1e-15 >= 0.0;
            in = cc[10] * i + cc[11] * u;
            yn = xn - C;
            f = g > 0.0 ? g : 0.0;
        } else {
            xn = fc[0] * x + fc[1] * v + fc[2] * i + fc[3] * u;
            yn = fc[9] * p->deflection_m;
            ok = yn - (xn - C) + 1e-15 >= 0.0;
            vn = fc[4] * v + fc[5] * i + fc[6] * u;
            in = fc[7] * i + fc[8] * u;
        }
        if (!ok || !(xn >= p->stroke_min_m && xn <= p->stroke_max_m)) {
            r->status = LB_HANDBACK; /* the Python plant steps this tick (event, stop) */
            r->i_ref_a = iref;
            r->latency_ns = lat;
            r->wall_ns = wall;
            return r->ticks;
        }
        p->saturated_ticks += sat;
        p->pos_m = xn;
        p->vel_m_per_s = vn;
        p->current_a = in;
        p->deflection_m = yn;
        c->pos_m[j] = xn;
        c->enc_pos_m[j] = enc;
        c->vel_m_per_s[j] = vn;
        c->current_a[j] = in;
        c->i_ref_a[j] = iref;
        c->force_true_n[j] = f;
        c->in_contact[j] = (uint8_t)(p->in_contact != 0);
        c->latency_ns[j] = lat;
        c->wall_ns[j] = wall;
        c->drive_state[j] = (uint8_t)r->drive_state;
        r->ticks = j + 1;
        if (!isfinite(xn)) {
            return r->ticks; /* the caller reports it */
        }
    }
    return r->ticks;
}
