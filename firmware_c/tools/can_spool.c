/*
 * can_spool: the recorder's bus listener (hil/recorder.py), and a paced frame source for
 * its benchmark (bench/recorder_bench.py). A host tool, not firmware.
 *
 *   can_spool listen --channel CH --out FILE
 *   can_spool pace   --channel CH [--node-id N] [--rate PAIRS_PER_S] [--seconds S]
 *                    [--burst PAIRS]
 *
 * listen: its own raw CAN socket on CH (like candump), a large receive buffer, the
 * kernel's receive time of every frame (SO_TIMESTAMPNS) and the socket's drop counter
 * (SO_RXQ_OVFL). Frames go to FILE as fixed-size records within 20 ms, so the
 * MCAP writer, which is slower, can lag behind and drain the file at its own pace without
 * the socket ever overflowing. SIGTERM (or the parent's death) reads what is still queued,
 * appends an end record with the final drop count and exits 0; an interface that goes
 * away (ENETDOWN, ENODEV) ends the file the same way, exit 3.
 *
 * FILE layout (native little-endian, checked by the reader):
 *   header, 16 bytes: "FHSPOOL1", u64 CLOCK_REALTIME ns when the socket was bound
 *   record, 32 bytes: u64 kernel rx time (CLOCK_REALTIME ns), u32 can_id (with the
 *     EFF/RTR/ERR flags), u32 drops so far, u8 len, u8 kind (0 frame, 1 end), 6 pad,
 *     8 data. The end record's can_id holds the number of frames written.
 *
 * pace: SENSOR(k) then an ACTUATION(k)-shaped frame, RATE pairs per second on an absolute
 * schedule (a busy-wait on CLOCK_MONOTONIC), for S seconds; prints one JSON line with
 * the frames sent. --burst sends that many pairs per due time with one sendmmsg (the
 * same mean rate, fewer system calls, for a slow VM). Layouts come from the generated
 * codec (proto/frames.h).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <linux/sock_diag.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "fh_err.h"
#include "frames.h"

#define BATCH 256
#define RCVBUF_BYTES (64 << 20)
#define REC_BYTES 32
/* Records are written in batches: at most this much later than the first of a batch, or
 * when OUT_RECS are pending. A write to the run folder costs milliseconds on the VM's 9p
 * share; one a frame would take the listener's time, and a listener that is killed loses
 * its whole future anyway. */
#define FLUSH_NS 20000000u
#define OUT_RECS 4096
/* After a read that emptied the queue, the listener naps before it polls again: the frames
 * carry the kernel's receive times, so reading them later changes nothing, and a wake-up
 * per frame (four a lockstep tick) doubled the tick loop's time in the VM (TCG). At 40,000
 * frames/s a nap queues some 200 frames, far below the receive buffer. */
#define NAP_NS 5000000L

#ifndef SO_RXQ_OVFL
#define SO_RXQ_OVFL 40
#endif
#ifndef SO_MEMINFO
#define SO_MEMINFO 55
#endif

static volatile sig_atomic_t g_stop;

static void on_stop(int sig)
{
    (void)sig;
    g_stop = 1;
}

static uint64_t now_ns(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static int open_can(const char *channel)
{
    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        fprintf(stderr, "can_spool: socket(PF_CAN): %s\n", strerror(errno));
        return -1;
    }
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(channel);
    if (addr.can_ifindex == 0) {
        fprintf(stderr, "can_spool: --channel %s: no such interface\n", channel);
        close(fd);
        return -1;
    }
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0) {
        fprintf(stderr, "can_spool: bind %s: %s\n", channel, strerror(errno));
        close(fd);
        return -1;
    }
    return fd;
}

static int write_all(int fd, const unsigned char *p, size_t n)
{
    while (n > 0) {
        const ssize_t w = write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) {
                continue;
            }
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

static void put_u32(unsigned char *p, uint32_t v)
{
    memcpy(p, &v, 4);
}

static void put_u64(unsigned char *p, uint64_t v)
{
    memcpy(p, &v, 8);
}

static uint32_t kernel_drops(int fd)
{
    uint32_t mem[SK_MEMINFO_VARS];
    socklen_t len = sizeof mem;
    memset(mem, 0, sizeof mem);
    if (getsockopt(fd, SOL_SOCKET, SO_MEMINFO, mem, &len) != 0 ||
        len < (socklen_t)((SK_MEMINFO_DROPS + 1) * sizeof(uint32_t))) {
        return 0;
    }
    return mem[SK_MEMINFO_DROPS];
}

static int listen_cmd(const char *channel, const char *out)
{
    /* the harness that started us (in a session of its own, so a terminal's Ctrl-C to its
     * process group does not reach us) stops us after the run's last frame, or dies: then
     * stop with it */
    const pid_t parent = getppid();
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) {
        return 0;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_stop; /* no SA_RESTART: a blocked recvmmsg returns EINTR */
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);

    const int fd = open_can(channel);
    if (fd < 0) {
        return 2;
    }
    int size = RCVBUF_BYTES, one = 1;
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &size, sizeof size) != 0) {
        setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, sizeof size); /* not root */
    }
    /* error frames too (controller state, bus-off, ...): the trace records them as events */
    const can_err_mask_t err_mask = CAN_ERR_MASK;
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0) {
        fprintf(stderr, "can_spool: CAN_RAW_ERR_FILTER: %s\n", strerror(errno));
        return 2;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) != 0 ||
        setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) != 0) {
        fprintf(stderr, "can_spool: SO_TIMESTAMPNS/SO_RXQ_OVFL: %s\n", strerror(errno));
        return 2;
    }
    const int ofd = open(out, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (ofd < 0) {
        fprintf(stderr, "can_spool: --out %s: %s\n", out, strerror(errno));
        return 2;
    }
    unsigned char head[16];
    memcpy(head, "FHSPOOL1", 8);
    put_u64(head + 8, now_ns(CLOCK_REALTIME));
    if (write_all(ofd, head, sizeof head) != 0) {
        fprintf(stderr, "can_spool: write %s: %s\n", out, strerror(errno));
        return 2;
    }

    static struct can_frame frames[BATCH];
    static char ctl[BATCH][CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t))];
    static struct iovec iov[BATCH];
    static struct mmsghdr msgs[BATCH];
    static unsigned char buf[OUT_RECS * REC_BYTES];
    uint32_t drops = 0, written = 0;
    int gone = 0;
    int pending = 0;
    uint64_t first_ns = 0; /* CLOCK_MONOTONIC when the oldest pending record was read */
    for (;;) {
        if (pending > 0 && (pending == OUT_RECS || now_ns(CLOCK_MONOTONIC) - first_ns >= FLUSH_NS)) {
            if (write_all(ofd, buf, (size_t)pending * REC_BYTES) != 0) {
                fprintf(stderr, "can_spool: write %s: %s\n", out, strerror(errno));
                return 2;
            }
            written += (uint32_t)pending;
            pending = 0;
        }
        if (!g_stop) {
            int wait_ms = -1;
            if (pending > 0) {
                const uint64_t age = now_ns(CLOCK_MONOTONIC) - first_ns;
                wait_ms = age >= FLUSH_NS ? 0 : (int)((FLUSH_NS - age) / 1000000u) + 1;
            }
            struct pollfd pfd = {fd, POLLIN, 0};
            const int r = poll(&pfd, 1, wait_ms);
            if (r < 0 && errno != EINTR) {
                fprintf(stderr, "can_spool: poll: %s\n", strerror(errno));
                return 2;
            }
            if (r <= 0) {
                continue; /* a flush is due, or the stop request came */
            }
        }
        const int room = OUT_RECS - pending < BATCH ? OUT_RECS - pending : BATCH;
        for (int i = 0; i < room; i++) {
            iov[i].iov_base = &frames[i];
            iov[i].iov_len = sizeof frames[i];
            memset(&msgs[i], 0, sizeof msgs[i]);
            msgs[i].msg_hdr.msg_iov = &iov[i];
            msgs[i].msg_hdr.msg_iovlen = 1;
            msgs[i].msg_hdr.msg_control = ctl[i];
            msgs[i].msg_hdr.msg_controllen = sizeof ctl[i];
        }
        /* after the stop request: only what is already queued, then the end record */
        const int n = recvmmsg(fd, msgs, (unsigned)room, MSG_DONTWAIT, NULL);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN || errno == EWOULDBLOCK) {
                if (g_stop) {
                    break;
                }
                continue;
            }
            if (errno == ENETDOWN || errno == ENODEV) {
                /* the interface went away: keep what was read, end the file, say so */
                fprintf(stderr, "can_spool: %s went away: %s\n", channel, strerror(errno));
                gone = 1;
                break;
            }
            fprintf(stderr, "can_spool: recvmmsg: %s\n", strerror(errno));
            return 2;
        }
        if (n > 0 && pending == 0) {
            first_ns = now_ns(CLOCK_MONOTONIC);
        }
        for (int i = 0; i < n; i++) {
            uint64_t ts = 0;
            for (struct cmsghdr *c = CMSG_FIRSTHDR(&msgs[i].msg_hdr); c != NULL;
                 c = CMSG_NXTHDR(&msgs[i].msg_hdr, c)) {
                if (c->cmsg_level != SOL_SOCKET) {
                    continue;
                }
                if (c->cmsg_type == SCM_TIMESTAMPNS) {
                    struct timespec t;
                    memcpy(&t, CMSG_DATA(c), sizeof t);
                    ts = (uint64_t)t.tv_sec * 1000000000u + (uint64_t)t.tv_nsec;
                } else if (c->cmsg_type == SO_RXQ_OVFL) {
                    memcpy(&drops, CMSG_DATA(c), sizeof drops);
                }
            }
            if (ts == 0) { /* no timestamp (should not happen): the time of reading */
                ts = now_ns(CLOCK_REALTIME);
            }
            unsigned char *r = buf + (size_t)(pending + i) * REC_BYTES;
            memset(r, 0, REC_BYTES);
            const struct can_frame *f = &frames[i];
            put_u64(r, ts);
            put_u32(r + 8, f->can_id);
            put_u32(r + 12, drops);
            r[16] = f->can_dlc > 8 ? 8 : f->can_dlc;
            memcpy(r + 24, f->data, r[16]);
        }
        pending += n;
        if (n > 0 && n < room && !g_stop) {
            const struct timespec nap = {0, NAP_NS};
            nanosleep(&nap, NULL); /* a stop request cuts it short (EINTR) */
        }
    }
    if (pending > 0) {
        if (write_all(ofd, buf, (size_t)pending * REC_BYTES) != 0) {
            fprintf(stderr, "can_spool: write %s: %s\n", out, strerror(errno));
            return 2;
        }
        written += (uint32_t)pending;
    }
    const uint32_t k_drops = kernel_drops(fd);
    unsigned char end[REC_BYTES];
    memset(end, 0, sizeof end);
    put_u64(end, now_ns(CLOCK_REALTIME));
    put_u32(end + 8, written);
    put_u32(end + 12, k_drops > drops ? k_drops : drops);
    end[17] = 1;
    if (write_all(ofd, end, sizeof end) != 0 || close(ofd) != 0) {
        fprintf(stderr, "can_spool: write %s: %s\n", out, strerror(errno));
        return 2;
    }
    close(fd);
    return gone ? 3 : 0;
}

#define MAX_BURST 64

static void to_can(struct can_frame *cf, const struct fh_can_frame *f)
{
    memset(cf, 0, sizeof *cf);
    cf->can_id = f->id;
    cf->can_dlc = f->dlc;
    memcpy(cf->data, f->data, f->dlc);
}

/* all n frames, in order; a full transmit queue is waited for rather than a frame lost */
static int send_frames(int fd, struct can_frame *cf, int n)
{
    struct iovec iov[2 * MAX_BURST];
    struct mmsghdr m[2 * MAX_BURST];
    memset(m, 0, sizeof m);
    for (int i = 0; i < n; i++) {
        iov[i].iov_base = &cf[i];
        iov[i].iov_len = sizeof cf[i];
        m[i].msg_hdr.msg_iov = &iov[i];
        m[i].msg_hdr.msg_iovlen = 1;
    }
    int done = 0;
    while (done < n) {
        const int r = sendmmsg(fd, m + done, (unsigned)(n - done), 0);
        if (r > 0) {
            done += r;
        } else if (r < 0 && errno != ENOBUFS && errno != EAGAIN && errno != EINTR) {
            return -1;
        }
    }
    return 0;
}

static int pace_cmd(const char *channel, uint8_t node, double rate, double seconds, int burst)
{
    const int fd = open_can(channel);
    if (fd < 0) {
        return 2;
    }
    const uint64_t period = (uint64_t)(1e9 / rate);
    const long n = (long)(rate * seconds);
    long late = 0;
    const uint64_t t0 = now_ns(CLOCK_MONOTONIC) + 1000000u;
    struct can_frame cf[2 * MAX_BURST];
    for (long k0 = 0; k0 < n; k0 += burst) {
        const uint64_t due = t0 + (uint64_t)k0 * period;
        uint64_t t;
        while ((t = now_ns(CLOCK_MONOTONIC)) < due) {
        }
        if (t > due + (uint64_t)burst * period) {
            late += burst;
        }
        int nf = 0;
        for (long k = k0; k < k0 + burst && k < n; k++) {
            struct fh_can_frame s, a;
            const struct frames_sensor sm = {(uint32_t)k & 0xFFFFFFu, (int64_t)k * 1000};
            const struct frames_actuation am = {(uint32_t)k & 0xFFFFFFu,
                                                0.001f * (float)(k % 100), false, 2};
            if (frames_pack_sensor(&s, node, &sm) != FH_OK ||
                frames_pack_actuation(&a, node, &am) != FH_OK) {
                fprintf(stderr, "can_spool: pace: cannot pack pair %ld\n", k);
                return 2;
            }
            to_can(&cf[nf++], &s);
            to_can(&cf[nf++], &a);
        }
        if (send_frames(fd, cf, nf) != 0) {
            fprintf(stderr, "can_spool: pace: send failed at pair %ld: %s\n", k0,
                    strerror(errno));
            return 2;
        }
    }
    const double wall = (double)(now_ns(CLOCK_MONOTONIC) - t0) / 1e9;
    printf("{\"frames_sent\": %ld, \"pairs\": %ld, \"rate_pairs_per_s\": %g, \"burst\": %d, "
           "\"wall_s\": %.6f, \"late_pairs\": %ld}\n", 2 * n, n, rate, burst, wall, late);
    close(fd);
    return 0;
}

static int usage(void)
{
    fprintf(stderr, "usage: can_spool listen --channel CH --out FILE\n"
                    "       can_spool pace --channel CH [--node-id N] [--rate PAIRS_PER_S]"
                    " [--seconds S] [--burst PAIRS]\n");
    return 2;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        return usage();
    }
    const char *channel = NULL, *out = NULL;
    long node = 1;
    double rate = 10000.0, seconds = 10.0;
    long burst = 1;
    for (int i = 2; i < argc; i += 2) {
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end = NULL;
        if (v == NULL) {
            fprintf(stderr, "can_spool: %s needs a value\n", argv[i]);
            return 2;
        }
        if (strcmp(argv[i], "--channel") == 0) {
            channel = v;
        } else if (strcmp(argv[i], "--out") == 0) {
            out = v;
        } else if (strcmp(argv[i], "--node-id") == 0) {
            node = strtol(v, &end, 0);
            if (*end != '\0' || node < (long)FRAMES_NODE_MIN || node > (long)FRAMES_NODE_MAX) {
                fprintf(stderr, "can_spool: --node-id %s: expected %d..%d\n", v, (int)FRAMES_NODE_MIN,
                        (int)FRAMES_NODE_MAX);
                return 2;
            }
        } else if (strcmp(argv[i], "--burst") == 0) {
            burst = strtol(v, &end, 0);
            if (*end != '\0' || burst < 1 || burst > MAX_BURST) {
                fprintf(stderr, "can_spool: --burst %s: expected 1..%d\n", v, MAX_BURST);
                return 2;
            }
        } else if (strcmp(argv[i], "--rate") == 0 || strcmp(argv[i], "--seconds") == 0) {
            const double d = strtod(v, &end);
            if (*end != '\0' || !(d > 0.0) || d > 1e6) {
                fprintf(stderr, "can_spool: %s %s: expected a positive number\n", argv[i], v);
                return 2;
            }
            *(argv[i][2] == 'r' ? &rate : &seconds) = d;
        } else {
            fprintf(stderr, "can_spool: unknown option %s\n", argv[i]);
            return usage();
        }
    }
    if (channel == NULL) {
        fprintf(stderr, "can_spool: --channel is required\n");
        return 2;
    }
    if (strcmp(argv[1], "listen") == 0) {
        if (out == NULL) {
            fprintf(stderr, "can_spool: listen: --out is required\n");
            return 2;
        }
        return listen_cmd(channel, out);
    }
    if (strcmp(argv[1], "pace") == 0) {
        return pace_cmd(channel, (uint8_t)node, rate, seconds, (int)burst);
    }
    return usage();
}
