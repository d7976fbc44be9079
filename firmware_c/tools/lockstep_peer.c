/*
 * lockstep_peer: the C side of the lockstep speed benchmark (bench/vm_lockstep.py).
 *
 *   lockstep_peer plant --channel CH [--node-id N] [--ticks N] [--warmup N] [--enable]
 *                       [--wait-idle-ms MS] [--timeout-ms MS]
 *   lockstep_peer pong  --channel CH [--node-id N] [--idle-exit-ms MS]
 *
 * plant: the plant's side of the protocol in C: SENSOR(k), then wait for ACTUATION(k);
 * prints one JSON line with the ticks per second of the timed ticks. Against `pong` it
 * measures the C <-> C floor of the bus; against the firmware, what a C plant would get.
 * pong: answers every SENSOR(k) with ACTUATION(k) at once, like a drive with no work.
 * Identifiers and layouts come from the generated codec (proto/frames.h), never re-typed.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "fh_err.h"
#include "frames.h"

#define SOCK_BUF_BYTES (1 << 20)
#define TICK_MASK FRAMES_TICK_MASK

struct opts {
    const char *mode;
    const char *channel;
    uint8_t node_id;
    long ticks, warmup, wait_idle_ms, timeout_ms, idle_exit_ms;
    bool enable;
};

static int usage(const char *why)
{
    fprintf(stderr,
            "lockstep_peer: %s\n"
            "usage: lockstep_peer plant --channel CH [--node-id N] [--ticks N] [--warmup N]\n"
            "                           [--enable] [--wait-idle-ms MS] [--timeout-ms MS]\n"
            "       lockstep_peer pong  --channel CH [--node-id N] [--idle-exit-ms MS]\n",
            why);
    return 2;
}

static bool parse_long(const char *s, long lo, long hi, long *out)
{
    char *end = NULL;
    errno = 0;
    const long v = strtol(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0' || v < lo || v > hi) {
        return false;
    }
    *out = v;
    return true;
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* A raw socket on ch that receives only `rx_id` (exact, standard data frames). */
static int open_bus(const char *ch, uint32_t rx_id, uint32_t rx_id2)
{
    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        fprintf(stderr, "lockstep_peer: cannot open a CAN socket: %s\n", strerror(errno));
        return -1;
    }
    const unsigned ifindex = if_nametoindex(ch);
    if (ifindex == 0u) {
        fprintf(stderr, "lockstep_peer: --channel %s: no such interface\n", ch);
        close(fd);
        return -1;
    }
    const canid_t mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
    const struct can_filter f[2] = { { .can_id = rx_id, .can_mask = mask },
                                     { .can_id = rx_id2, .can_mask = mask } };
    const int buf = SOCK_BUF_BYTES;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, f, sizeof f) != 0) {
        fprintf(stderr, "lockstep_peer: cannot set filters on %s: %s\n", ch, strerror(errno));
        close(fd);
        return -1;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &buf, sizeof buf) != 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        fprintf(stderr, "lockstep_peer: cannot bind to %s: %s\n", ch, strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

static void set_timeout_ms(int fd, long ms)
{
    struct timeval tv = { .tv_sec = ms / 1000, .tv_usec = (suseconds_t)((ms % 1000) * 1000) };
    (void)setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
}

static bool put(int fd, const struct fh_can_frame *f)
{
    struct can_frame cf;
    memset(&cf, 0, sizeof cf);
    cf.can_id = f->id;
    cf.can_dlc = f->dlc;
    memcpy(cf.data, f->data, f->dlc);
    return write(fd, &cf, sizeof cf) == (ssize_t)sizeof cf;
}

/* 1: frame read; 0: timeout; -1: error. */
static int get(int fd, struct fh_can_frame *f)
{
    struct can_frame cf;
    const ssize_t n = read(fd, &cf, sizeof cf);
    if (n < 0) {
        return (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) ? 0 : -1;
    }
    if (n != (ssize_t)sizeof cf) {
        return -1;
    }
    f->id = cf.can_id & CAN_SFF_MASK;
    f->dlc = cf.can_dlc > FH_CAN_MAX_DLC ? FH_CAN_MAX_DLC : cf.can_dlc;
    memcpy(f->data, cf.data, f->dlc);
    return 1;
}

static int run_pong(const struct opts *o)
{
    uint32_t sensor_id;
    if (frames_id(FRAMES_MSG_SENSOR, o->node_id, &sensor_id) != FH_OK) {
        return usage("--node-id out of range");
    }
    const int fd = open_bus(o->channel, sensor_id, sensor_id);
    if (fd < 0) {
        return 1;
    }
    set_timeout_ms(fd, o->idle_exit_ms);
    /* the plant may start once this line is out: its first SENSOR is not lost */
    printf("{\"mode\": \"pong\", \"ready\": true}\n");
    fflush(stdout);
    long answered = 0;
    for (;;) {
        struct fh_can_frame in, out;
        struct frames_sensor s;
        const int r = get(fd, &in);
        if (r <= 0) {
            break; /* quiet for idle_exit_ms: the plant is done */
        }
        if (frames_unpack_sensor(&in, o->node_id, &s) != FH_OK) {
            continue;
        }
        const struct frames_actuation a = { .tick = s.tick, .i_ref_a = 0.0f,
                                            .saturated = false,
                                            .state = FRAMES_STATE_ENABLED };
        if (frames_pack_actuation(&out, o->node_id, &a) != FH_OK || !put(fd, &out)) {
            fprintf(stderr, "lockstep_peer: pong: send failed: %s\n", strerror(errno));
            close(fd);
            return 1;
        }
        answered++;
    }
    close(fd);
    printf("{\"mode\": \"pong\", \"answered\": %ld}\n", answered);
    return 0;
}

static int wait_idle(int fd, const struct opts *o)
{
    const double deadline = now_s() + (double)o->wait_idle_ms * 1e-3;
    set_timeout_ms(fd, 50);
    while (now_s() < deadline) {
        struct fh_can_frame f;
        struct frames_status st;
        if (get(fd, &f) == 1 && frames_unpack_status(&f, o->node_id, &st) == FH_OK &&
            st.state == FRAMES_STATE_IDLE) {
            return 0;
        }
    }
    fprintf(stderr, "lockstep_peer: no STATUS IDLE from node %u on %s within %ld ms\n",
            (unsigned)o->node_id, o->channel, o->wait_idle_ms);
    return -1;
}

static int run_plant(const struct opts *o)
{
    uint32_t act_id, status_id;
    if (frames_id(FRAMES_MSG_ACTUATION, o->node_id, &act_id) != FH_OK ||
        frames_id(FRAMES_MSG_STATUS, o->node_id, &status_id) != FH_OK) {
        return usage("--node-id out of range");
    }
    const int fd = open_bus(o->channel, act_id, status_id);
    if (fd < 0) {
        return 1;
    }
    if (o->wait_idle_ms > 0 && wait_idle(fd, o) != 0) {
        close(fd);
        return 1;
    }
    struct fh_can_frame f;
    if (o->enable) { /* the drive runs its control law per tick, as in a HIL run */
        const struct frames_command c = { .mode = FRAMES_MODE_FORCE, .clear_fault = false,
                                          .seq = 1, .force_cmd_n = 0.0f };
        if (frames_pack_command(&f, o->node_id, &c) != FH_OK || !put(fd, &f)) {
            fprintf(stderr, "lockstep_peer: cannot send COMMAND: %s\n", strerror(errno));
            close(fd);
            return 1;
        }
    }
    set_timeout_ms(fd, o->timeout_ms);
    long other = 0;
    double t0 = now_s();
    const long total = o->warmup + o->ticks;
    for (long k = 0; k < total; k++) {
        if (k == o->warmup) {
            t0 = now_s();
        }
        const struct frames_sensor s = { .tick = (uint32_t)k & TICK_MASK, .pos_raw = 0 };
        if (frames_pack_sensor(&f, o->node_id, &s) != FH_OK || !put(fd, &f)) {
            fprintf(stderr, "lockstep_peer: SENSOR %ld: send failed: %s\n", k, strerror(errno));
            close(fd);
            return 1;
        }
        for (;;) {
            struct frames_actuation a;
            const int r = get(fd, &f);
            if (r <= 0) {
                fprintf(stderr, "lockstep_peer: no ACTUATION for tick %ld within %ld ms\n", k,
                        o->timeout_ms);
                close(fd);
                return 1;
            }
            if (frames_unpack_actuation(&f, o->node_id, &a) == FH_OK &&
                a.tick == ((uint32_t)k & TICK_MASK)) {
                break;
            }
            other++;
        }
    }
    const double wall = now_s() - t0;
    close(fd);
    struct rusage ru;
    (void)getrusage(RUSAGE_SELF, &ru); /* warm-up included: CPU per tick is an upper bound */
    const double cpu_us = ((double)ru.ru_utime.tv_sec + (double)ru.ru_stime.tv_sec) * 1e6 +
                          (double)ru.ru_utime.tv_usec + (double)ru.ru_stime.tv_usec;
    printf("{\"mode\": \"plant\", \"ticks\": %ld, \"wall_s\": %.6f, \"ticks_per_s\": %.1f, "
           "\"cpu_us_per_tick\": %.2f, \"other_frames\": %ld}\n",
           o->ticks, wall, wall > 0.0 ? (double)o->ticks / wall : 0.0, cpu_us / (double)total,
           other);
    return 0;
}

int main(int argc, char **argv)
{
    struct opts o = { .mode = NULL, .channel = NULL, .node_id = 1, .ticks = 10000,
                      .warmup = 200, .wait_idle_ms = 0, .timeout_ms = 5000,
                      .idle_exit_ms = 3000, .enable = false };
    if (argc < 2) {
        return usage("missing mode (plant or pong)");
    }
    o.mode = argv[1];
    if (strcmp(o.mode, "plant") != 0 && strcmp(o.mode, "pong") != 0) {
        return usage("mode must be plant or pong");
    }
    for (int i = 2; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--enable") == 0) {
            o.enable = true;
            continue;
        }
        if (i + 1 >= argc) {
            return usage("an option is missing its value");
        }
        const char *v = argv[++i];
        long n = 0;
        if (strcmp(a, "--channel") == 0) {
            o.channel = v;
        } else if (strcmp(a, "--node-id") == 0 &&
                   parse_long(v, FRAMES_NODE_MIN, FRAMES_NODE_MAX, &n)) {
            o.node_id = (uint8_t)n;
        } else if (strcmp(a, "--ticks") == 0 && parse_long(v, 1, 100000000L, &n)) {
            o.ticks = n;
        } else if (strcmp(a, "--warmup") == 0 && parse_long(v, 0, 100000000L, &n)) {
            o.warmup = n;
        } else if (strcmp(a, "--wait-idle-ms") == 0 && parse_long(v, 0, 3600000L, &n)) {
            o.wait_idle_ms = n;
        } else if (strcmp(a, "--timeout-ms") == 0 && parse_long(v, 1, 3600000L, &n)) {
            o.timeout_ms = n;
        } else if (strcmp(a, "--idle-exit-ms") == 0 && parse_long(v, 1, 3600000L, &n)) {
            o.idle_exit_ms = n;
        } else {
            fprintf(stderr, "lockstep_peer: %s %s: unknown option or bad value\n", a, v);
            return 2;
        }
    }
    if (o.channel == NULL || strlen(o.channel) >= IFNAMSIZ) {
        return usage("--channel is required (an interface name, e.g. vcan0)");
    }
    return strcmp(o.mode, "plant") == 0 ? run_plant(&o) : run_pong(&o);
}
