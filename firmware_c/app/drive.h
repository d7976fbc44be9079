/*
 * forcehil app: the drive state machine, port-agnostic. The port feeds it received
 * frames (drive_on_frame) and polls it between frames (drive_poll); it sends through
 * the HAL. States and fault codes are the DBC's value tables. now_ns is the HAL clock's
 * monotonic time of the event; the clock itself is read only to time the control step.
 */
#ifndef FH_DRIVE_H
#define FH_DRIVE_H

#include <stdbool.h>
#include <stdint.h>

#include "core_step.h"
#include "frames.h"
#include "hal.h"
#include "params.h"
#include "uds_server.h"

#define DRIVE_STATUS_PERIOD_NS 100000000ull   /* wall heartbeat while no SENSOR arrives */
/* Frames the drive cannot trust are counted (malformed/late) and get no answer; a run of
 * them while ENABLED is a fault, so one glitch never stops the loop but a broken link does. */
#define DRIVE_SENSOR_BAD_RUN 3u        /* untrusted SENSORs in a row -> CORRUPT/IMPLAUSIBLE */
#define DRIVE_LATE_RESYNC_RUN 16u      /* late SENSORs in a row -> take the new sequence */
#define DRIVE_FLOOD_FRAMES 64u         /* own-id frames without an accepted SENSOR -> BUS_FLOOD */
#define DRIVE_VEL_PLAUSIBLE_M_PER_S 10.0 /* no drive of this class moves faster */
/* One SENSOR stream has one position per tick, and frames come late only as copies or
 * within a short reorder. Anything else that is late means a second writer: a tick seen
 * with another position faults SENSOR_CONFLICT at once; late frames further back than a
 * reorder, each after an accepted one (interleaved), fault at the third within the
 * history. The drive acts on at most DRIVE_REORDER_TICKS + 1 frames of a second stream. */
#define DRIVE_SENSOR_HISTORY 32u       /* accepted (tick, position) pairs remembered */
#define DRIVE_REORDER_TICKS 2u         /* a late frame this close behind may be reordered */
#define DRIVE_CONFLICT_RUN 3u          /* unexplained interleaved late frames -> CONFLICT */
/* E2E (protocols/e2e.toml): a frame failing its CRC is malformed and never acted on; a
 * run of DRIVE_SENSOR_BAD_RUN SENSORs faults SENSOR_CRC. SENSOR's alive counter is its tick
 * (the checks above). COMMAND's is seq: a FORCE command is taken only 1..MAX_DELTA ahead of
 * the last COMMAND taken (else it is a copy or stale: counted late, ignored); a command that
 * cannot make the drive act (DISABLE, or any in FAULT) is taken whatever its seq and
 * restarts the sequence, so a host that restarted is heard. */

struct drive_config {
    uint8_t node_id;               /* 1..15 */
    struct param_set params;
    uint64_t watchdog_timeout_ns;  /* 0: watchdog_ticks * period_s */
    uint8_t fw_major, fw_minor, fw_patch;
};

struct drive_counters {
    uint32_t late, missing, malformed;  /* saturate at FRAMES_COUNTER_MAX */
    uint32_t send_errors;               /* frames the HAL refused (not on the wire) */
};

struct drive {
    struct hal_can can;
    struct hal_clock clock;
    uint8_t node_id;
    uint8_t fw_major, fw_minor, fw_patch;
    struct core_config core_cfg;
    struct core_state core;
    uint32_t watchdog_ticks;
    uint32_t telemetry_decimation, status_decimation;
    uint64_t watchdog_timeout_ns;

    enum frames_state state;
    enum frames_fault fault;
    float force_cmd_n;
    bool latch_pending;       /* next accepted SENSOR sets the reference position */
    int64_t pos_raw_ref;
    int64_t pos_raw_last;     /* last accepted position, for the plausibility check */
    int64_t pos_step_max_raw; /* DRIVE_VEL_PLAUSIBLE_M_PER_S x period_s, in counts */
    uint32_t bad_run, late_run, frames_since_sensor;
    uint32_t hist_tick[DRIVE_SENSOR_HISTORY];
    int64_t hist_pos[DRIVE_SENSOR_HISTORY];
    uint32_t hist_len, hist_next;
    uint32_t conflict_count, conflict_window;  /* unexplained late frames, ticks left */
    bool stop_pending;        /* FAULT entered with no ACTUATION sent since: send a zero */
    bool have_seq;            /* a COMMAND was taken: last_seq is its seq */
    uint8_t last_seq;
    float force_cmd_max_n;

    bool have_tick;
    uint32_t last_tick;
    uint64_t last_sensor_ns;  /* last accepted SENSOR (or enable) */
    uint64_t last_status_ns;
    uint32_t telemetry_count, status_count;
    uint8_t heartbeat;
    bool status_pending;

    struct drive_counters counters;
    float i_ref_a;            /* last sent */
    bool saturated;

    struct param_set params;  /* in force; UDS writes replace it while not ENABLED */
    uint64_t cfg_watchdog_timeout_ns;
    struct uds_server *uds;   /* NULL: no diagnostics */
};

/**
 * Validate the configuration and enter BOOT.
 * @retval 0 ready
 * @retval FH_ERR_INVAL NULL argument or HAL without mandatory ops
 * @retval FH_ERR_RANGE node id outside 1..15, or a parameter the control core rejects
 *         (core_config_problem() on drive_core_config() says which)
 */
int drive_init(struct drive *d, const struct drive_config *cfg, const struct hal_can *can,
               const struct hal_clock *clock);

/** The core parameters of a parameter set (names as params.toml). */
void drive_core_config(const struct param_set *ps, struct core_config *out);

/**
 * BOOT -> IDLE and send the first STATUS (+ STATUS_COUNTERS).
 * @retval 0 done
 * @retval FH_ERR_STATE not in BOOT
 * @retval other the HAL's send error (the state still changed)
 */
int drive_start(struct drive *d, uint64_t now_ns);

/**
 * Handle one received frame. Frames of other nodes or messages are ignored.
 * @retval 0 handled (including counted-and-ignored frames)
 * @retval FH_ERR_INVAL NULL drive, or data NULL with dlc > 0
 * @retval other the first HAL send error of the frames this caused (all were tried)
 */
int drive_on_frame(struct drive *d, uint32_t id, const uint8_t *data, uint8_t dlc,
                   uint64_t now_ns);

/**
 * Time-based duties: sensor timeout watchdog while ENABLED, wall heartbeat STATUS.
 * @retval 0 done
 * @retval other a HAL send error
 */
int drive_poll(struct drive *d, uint64_t now_ns);

/** Nanoseconds from now_ns until drive_poll has a frame-independent duty that cannot
 *  wait (the watchdog's deadline; a pending STATUS or stop: 0), UINT64_MAX if none. A
 *  port that waits for frames waits at most this long, so the watchdog fires on time,
 *  not at the port's next wake-up. */
uint64_t drive_poll_due_ns(const struct drive *d, uint64_t now_ns);

/** Route this node's UDS_REQUEST frames to uds (and poll it from drive_poll). */
void drive_attach_uds(struct drive *d, struct uds_server *uds);

/** UDS hooks (for boot_uds_app): a parameter DID reads/writes 4 bytes, IEEE-754 float32
 *  big-endian, in the parameter's unit. Writes only while not ENABLED (0x22), within
 *  the declared range and accepted by the control core (else 0x31). @return an NRC */
uint8_t drive_uds_read_did(struct drive *d, uint16_t did, uint8_t *out, uint16_t cap,
                           uint16_t *len);
uint8_t drive_uds_write_did(struct drive *d, uint16_t did, const uint8_t *data, uint16_t len);
/** Programming session only while not ENABLED. @return an NRC */
uint8_t drive_uds_session_check(struct drive *d, uint8_t session);

#endif
