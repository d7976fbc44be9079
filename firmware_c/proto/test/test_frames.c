/*
 * The generated codec against the shared vectors in protocols/vectors/frames.txt, and
 * the node-aware wrappers of frames.c.
 *
 * For each vector, each physical value is encoded with the generated encoder and the
 * frame packed; the bytes must match. Where float cannot hold the raw value exactly
 * (40-bit positions, 32-bit currents and forces, and in general raws >= 2^20, where the
 * float division can move it by one step), the raw integer is computed in double
 * (round(value / scale)) and packed, and the float encoder is only required to be within
 * its float rounding of it.
 * Decoding: the unpacked raw integers must equal those, and the generated float decoder
 * must return the value within half a scale step (or, for raws beyond 2^24, within the
 * float's own rounding of the value).
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "e2e.h"
#include "fh_err.h"
#include "fh_test.h"
#include "forcehil_can.h"
#include "frames.h"

#ifndef FRAMES_VECTORS_PATH
#error "FRAMES_VECTORS_PATH must name protocols/vectors/frames.txt"
#endif
#ifndef E2E_VECTORS_PATH
#error "E2E_VECTORS_PATH must name protocols/vectors/e2e.txt"
#endif

struct sig {
    const char *msg;
    const char *name;
    double scale;
    size_t offset, size;
    int is_signed;
    int64_t (*enc)(float);
    float (*dec)(int64_t);
};

#define W(m, s, T)                                                                    \
    static int64_t enc_##m##_##s(float v) { return (int64_t)forcehil_can_##m##_##s##_encode(v); } \
    static float dec_##m##_##s(int64_t r) { return forcehil_can_##m##_##s##_decode((T)r); }
#define S(M, m, s, T, sc, sg)                                                         \
    { #M, #s, sc, offsetof(struct forcehil_can_##m##_t, s), sizeof(T), sg, enc_##m##_##s, \
      dec_##m##_##s }

W(command, mode, uint8_t)
W(command, clear_fault, uint8_t)
W(command, seq, uint8_t)
W(command, force_cmd_n, int32_t)
W(command, crc, uint8_t)
W(sensor, crc, uint8_t)
W(actuation, crc, uint8_t)
W(sensor, tick, uint32_t)
W(sensor, pos_m, int64_t)
W(actuation, tick, uint32_t)
W(actuation, i_ref_a, int32_t)
W(actuation, saturated, uint8_t)
W(actuation, state, uint8_t)
W(status, state, uint8_t)
W(status, fault_code, uint8_t)
W(status, fw_major, uint8_t)
W(status, fw_minor, uint8_t)
W(status, fw_patch, uint8_t)
W(status, heartbeat, uint8_t)
W(status, tick_lo, uint16_t)
W(status_counters, late, uint32_t)
W(status_counters, missing, uint32_t)
W(status_counters, malformed, uint32_t)
W(telemetry_force, tick_lo, uint16_t)
W(telemetry_force, force_hat_n, int32_t)
W(telemetry_force, dist_hat_n, int32_t)
W(telemetry_ctrl, tick_lo, uint16_t)
W(telemetry_ctrl, acc_ref_m_per_s2, int32_t)
W(telemetry_ctrl, exec_time_us, uint16_t)

static const struct sig sigs[] = {
    S(COMMAND, command, mode, uint8_t, 1, 0),
    S(COMMAND, command, clear_fault, uint8_t, 1, 0),
    S(COMMAND, command, seq, uint8_t, 1, 0),
    S(COMMAND, command, force_cmd_n, int32_t, 1e-6, 1),
    S(COMMAND, command, crc, uint8_t, 1, 0),
    S(SENSOR, sensor, crc, uint8_t, 1, 0),
    S(ACTUATION, actuation, crc, uint8_t, 1, 0),
    S(SENSOR, sensor, tick, uint32_t, 1, 0),
    S(SENSOR, sensor, pos_m, int64_t, 1e-11, 1),
    S(ACTUATION, actuation, tick, uint32_t, 1, 0),
    S(ACTUATION, actuation, i_ref_a, int32_t, 1e-7, 1),
    S(ACTUATION, actuation, saturated, uint8_t, 1, 0),
    S(ACTUATION, actuation, state, uint8_t, 1, 0),
    S(STATUS, status, state, uint8_t, 1, 0),
    S(STATUS, status, fault_code, uint8_t, 1, 0),
    S(STATUS, status, fw_major, uint8_t, 1, 0),
    S(STATUS, status, fw_minor, uint8_t, 1, 0),
    S(STATUS, status, fw_patch, uint8_t, 1, 0),
    S(STATUS, status, heartbeat, uint8_t, 1, 0),
    S(STATUS, status, tick_lo, uint16_t, 1, 0),
    S(STATUS_COUNTERS, status_counters, late, uint32_t, 1, 0),
    S(STATUS_COUNTERS, status_counters, missing, uint32_t, 1, 0),
    S(STATUS_COUNTERS, status_counters, malformed, uint32_t, 1, 0),
    S(TELEMETRY_FORCE, telemetry_force, tick_lo, uint16_t, 1, 0),
    S(TELEMETRY_FORCE, telemetry_force, force_hat_n, int32_t, 1e-5, 1),
    S(TELEMETRY_FORCE, telemetry_force, dist_hat_n, int32_t, 1e-4, 1),
    S(TELEMETRY_CTRL, telemetry_ctrl, tick_lo, uint16_t, 1, 0),
    S(TELEMETRY_CTRL, telemetry_ctrl, acc_ref_m_per_s2, int32_t, 1e-5, 1),
    S(TELEMETRY_CTRL, telemetry_ctrl, exec_time_us, uint16_t, 0.01, 0),
};

static void put_raw(void *msg, const struct sig *s, int64_t raw)
{
    unsigned char *p = (unsigned char *)msg + s->offset;
    switch (s->size) {
    case 1: { uint8_t v = (uint8_t)raw; memcpy(p, &v, 1); break; }
    case 2: { uint16_t v = (uint16_t)raw; memcpy(p, &v, 2); break; }
    case 4: if (s->is_signed) { int32_t v = (int32_t)raw; memcpy(p, &v, 4); }
            else { uint32_t v = (uint32_t)raw; memcpy(p, &v, 4); } break;
    default: memcpy(p, &raw, 8); break;
    }
}

static int64_t get_raw(const void *msg, const struct sig *s)
{
    const unsigned char *p = (const unsigned char *)msg + s->offset;
    switch (s->size) {
    case 1: { uint8_t v; memcpy(&v, p, 1); return v; }
    case 2: { uint16_t v; memcpy(&v, p, 2); return v; }
    case 4: if (s->is_signed) { int32_t v; memcpy(&v, p, 4); return v; }
            else { uint32_t v; memcpy(&v, p, 4); return v; }
    default: { int64_t v; memcpy(&v, p, 8); return v; }
    }
}

static int pack(const char *msg, uint8_t *dst, const void *m)
{
    if (!strcmp(msg, "COMMAND")) return forcehil_can_command_pack(dst, m, 8);
    if (!strcmp(msg, "SENSOR")) return forcehil_can_sensor_pack(dst, m, 8);
    if (!strcmp(msg, "ACTUATION")) return forcehil_can_actuation_pack(dst, m, 8);
    if (!strcmp(msg, "STATUS")) return forcehil_can_status_pack(dst, m, 8);
    if (!strcmp(msg, "STATUS_COUNTERS")) return forcehil_can_status_counters_pack(dst, m, 8);
    if (!strcmp(msg, "TELEMETRY_FORCE")) return forcehil_can_telemetry_force_pack(dst, m, 8);
    if (!strcmp(msg, "TELEMETRY_CTRL")) return forcehil_can_telemetry_ctrl_pack(dst, m, 8);
    if (!strcmp(msg, "UDS_REQUEST")) return forcehil_can_uds_request_pack(dst, m, 8);
    if (!strcmp(msg, "UDS_RESPONSE")) return forcehil_can_uds_response_pack(dst, m, 8);
    return -1;
}

static int unpack(const char *msg, void *m, const uint8_t *src)
{
    if (!strcmp(msg, "COMMAND")) return forcehil_can_command_unpack(m, src, 8);
    if (!strcmp(msg, "SENSOR")) return forcehil_can_sensor_unpack(m, src, 8);
    if (!strcmp(msg, "ACTUATION")) return forcehil_can_actuation_unpack(m, src, 8);
    if (!strcmp(msg, "STATUS")) return forcehil_can_status_unpack(m, src, 8);
    if (!strcmp(msg, "STATUS_COUNTERS")) return forcehil_can_status_counters_unpack(m, src, 8);
    if (!strcmp(msg, "TELEMETRY_FORCE")) return forcehil_can_telemetry_force_unpack(m, src, 8);
    if (!strcmp(msg, "TELEMETRY_CTRL")) return forcehil_can_telemetry_ctrl_unpack(m, src, 8);
    if (!strcmp(msg, "UDS_REQUEST")) return forcehil_can_uds_request_unpack(m, src, 8);
    if (!strcmp(msg, "UDS_RESPONSE")) return forcehil_can_uds_response_unpack(m, src, 8);
    return -1;
}

static const struct sig *find_sig(const char *msg, const char *name)
{
    for (size_t i = 0; i < sizeof sigs / sizeof sigs[0]; i++) {
        if (!strcmp(sigs[i].msg, msg) && !strcmp(sigs[i].name, name)) {
            return &sigs[i];
        }
    }
    return NULL;
}

/* value / scale in float carries up to ~3 float roundings (value, scale, quotient):
 * below 2^20 that is < 0.2 of a raw step, so the float encoder must be exact; above,
 * it may be off by one (e.g. dist_hat_n = 838.8607 encodes to 8388608, one past the
 * 24-bit maximum, which would wrap: frames.c clamps inside the range for that reason). */
#define FLOAT_EXACT_RAW 1048576.0   /* 2^20 */

static int check_vector(char *line, unsigned lineno)
{
    const char *msg = strtok(line, " \t\r\n");
    const char *hex = strtok(NULL, " \t\r\n");
    if (msg == NULL || hex == NULL || strlen(hex) != 16) {
        printf("FAIL line %u: malformed vector\n", lineno);
        return 1;
    }
    uint8_t want[8];
    for (int i = 0; i < 8; i++) {
        char b[3] = { hex[2 * i], hex[2 * i + 1], 0 };
        want[i] = (uint8_t)strtoul(b, NULL, 16);
    }
    union { struct forcehil_can_sensor_t s; uint8_t any[64]; } m, back;
    memset(&m, 0, sizeof m);
    const struct sig *seen[8];
    double values[8];
    int64_t raws[8];
    int n = 0;
    char *tok;
    while ((tok = strtok(NULL, " \t\r\n")) != NULL && n < 8) {
        char *eq = strchr(tok, '=');
        CHECK(eq != NULL);
        if (eq == NULL) return 1;
        *eq = '\0';
        const struct sig *s = find_sig(msg, tok);
        CHECK(s != NULL);
        if (s == NULL) { printf("  line %u: unknown signal %s.%s\n", lineno, msg, tok); return 1; }
        const double v = strtod(eq + 1, NULL);
        const double raw_d = llround(v / s->scale);
        const int64_t raw_f = s->enc((float)v);
        int64_t raw = raw_f;
        if (fabs(raw_d) < FLOAT_EXACT_RAW) {
            CHECK_EQ_INT(raw_f, (int64_t)raw_d);
        } else {
            /* float encoder: value and scale each rounded to 24 bits, then divided */
            CHECK(fabs((double)raw_f - raw_d) <= 4.0 * FLT_EPSILON * fabs(raw_d) + 1.0);
            raw = (int64_t)raw_d;
        }
        put_raw(&m, s, raw);
        seen[n] = s;
        values[n] = v;
        raws[n] = raw;
        n++;
    }
    uint8_t got[8] = { 0 };
    CHECK_EQ_INT(pack(msg, got, &m), 8);
    int bad = memcmp(got, want, 8) != 0;
    CHECK(!bad);
    if (bad) printf("  line %u: %s bytes differ\n", lineno, msg);
    /* the vector's CRC byte is the one the hand-written E2E code computes (node 1) */
    const char *prot[] = { "SENSOR", "ACTUATION", "COMMAND" };
    const enum frames_msg pm[] = { FRAMES_MSG_SENSOR, FRAMES_MSG_ACTUATION, FRAMES_MSG_COMMAND };
    for (int i = 0; i < 3; i++) {
        uint32_t id;
        if (!strcmp(msg, prot[i]) && frames_id(pm[i], 1, &id) == FH_OK) {
            CHECK_EQ_INT(e2e_frame_crc(id, want, 7u), want[7]);
        }
    }
    memset(&back, 0, sizeof back);
    CHECK_EQ_INT(unpack(msg, &back, want), 0);
    for (int i = 0; i < n; i++) {
        const struct sig *s = seen[i];
        const int64_t r = get_raw(&back, s);
        CHECK_EQ_INT(r, raws[i]);
        const double dec = s->dec(r);
        double tol = 0.5 * s->scale;
        if (fabs((double)r) >= FLOAT_EXACT_RAW) {
            tol += 2.0 * FLT_EPSILON * fabs(values[i]);
        }
        CHECK_NEAR(dec, values[i], tol);
    }
    return 0;
}

static void test_vectors(void)
{
    FILE *f = fopen(FRAMES_VECTORS_PATH, "r");
    CHECK(f != NULL);
    if (f == NULL) {
        return;
    }
    char line[512];
    unsigned lineno = 0, vectors = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        lineno++;
        const char *p = line + strspn(line, " \t");
        if (*p == '#' || *p == '\n' || *p == '\0') continue;
        check_vector(line, lineno);
        vectors++;
    }
    fclose(f);
    CHECK(vectors >= 10);
    printf("  %u vectors\n", vectors);
}

static int hex_bytes(const char *hex, uint8_t *out, size_t cap)
{
    if (!strcmp(hex, "-")) {
        return 0;
    }
    const size_t n = strlen(hex) / 2;
    if (n > cap || strlen(hex) % 2) {
        return -1;
    }
    for (size_t i = 0; i < n; i++) {
        char b[3] = { hex[2 * i], hex[2 * i + 1], 0 };
        out[i] = (uint8_t)strtoul(b, NULL, 16);
    }
    return (int)n;
}

static int unpack_protected(const char *msg, const struct fh_can_frame *f, uint8_t node)
{
    struct frames_sensor s;
    struct frames_actuation a;
    struct frames_command c;
    if (!strcmp(msg, "SENSOR")) return frames_unpack_sensor(f, node, &s);
    if (!strcmp(msg, "ACTUATION")) return frames_unpack_actuation(f, node, &a);
    if (!strcmp(msg, "COMMAND")) return frames_unpack_command(f, node, &c);
    return FH_ERR_INVAL;
}

static enum frames_msg msg_of(const char *msg)
{
    return !strcmp(msg, "SENSOR") ? FRAMES_MSG_SENSOR
         : !strcmp(msg, "ACTUATION") ? FRAMES_MSG_ACTUATION : FRAMES_MSG_COMMAND;
}

/* protocols/vectors/e2e.txt: the CRC itself, and frames valid for one node's id only;
 * every single-bit error of such a frame is caught. */
static void test_e2e_vectors(void)
{
    FILE *fp = fopen(E2E_VECTORS_PATH, "r");
    CHECK(fp != NULL);
    if (fp == NULL) {
        return;
    }
    const uint8_t check[] = "123456789";
    CHECK_EQ_INT(e2e_crc8(check, 9), E2E_CRC8_CHECK);
    char line[512];
    unsigned crcs = 0, frames = 0;
    while (fgets(line, sizeof line, fp) != NULL) {
        const char *kind = strtok(line, " \t\r\n");
        if (kind == NULL || kind[0] == '#') continue;
        if (!strcmp(kind, "CRC8")) {
            uint8_t b[64];
            const int n = hex_bytes(strtok(NULL, " \t\r\n"), b, sizeof b);
            const unsigned want = (unsigned)strtoul(strtok(NULL, " \t\r\n"), NULL, 16);
            CHECK(n >= 0);
            CHECK_EQ_INT(e2e_crc8(n > 0 ? b : NULL, n > 0 ? (size_t)n : 0u), want);
            crcs++;
        } else if (!strcmp(kind, "FRAME")) {
            const char *msg = strtok(NULL, " \t\r\n");
            const uint8_t node = (uint8_t)strtoul(strtok(NULL, " \t\r\n"), NULL, 10);
            struct fh_can_frame f = { .dlc = 8 };
            CHECK_EQ_INT(hex_bytes(strtok(NULL, " \t\r\n"), f.data, 8), 8);
            CHECK_EQ_INT(frames_id(msg_of(msg), node, &f.id), FH_OK);
            CHECK_EQ_INT(unpack_protected(msg, &f, node), FH_OK);
            for (unsigned bit = 0; bit < 64u; bit++) {
                struct fh_can_frame g = f;
                g.data[bit / 8u] ^= (uint8_t)(1u << (bit % 8u));
                CHECK_EQ_INT(unpack_protected(msg, &g, node), FH_ERR_CRC);
            }
            uint32_t other;   /* the same data under node 1's identifier fails */
            CHECK_EQ_INT(frames_id(msg_of(msg), 1, &other), FH_OK);
            CHECK(e2e_frame_crc(other, f.data, 7u) != f.data[7]);
            frames++;
        }
    }
    fclose(fp);
    CHECK(crcs >= 5 && frames >= 6);
    printf("  %u CRC and %u frame E2E vectors\n", crcs, frames);
}

static void test_wrappers(void)
{
    uint32_t id;
    CHECK_EQ_INT(frames_id(FRAMES_MSG_SENSOR, 1, &id), FH_OK);
    CHECK_EQ_INT(id, 0x21);
    CHECK_EQ_INT(frames_id(FRAMES_MSG_ACTUATION, 15, &id), FH_OK);
    CHECK_EQ_INT(id, 0x3F);
    CHECK_EQ_INT(frames_id(FRAMES_MSG_ACTUATION, 0, &id), FH_ERR_RANGE);
    CHECK_EQ_INT(frames_id(FRAMES_MSG_ACTUATION, 16, &id), FH_ERR_RANGE);
    enum frames_msg m;
    CHECK_EQ_INT(frames_classify(0x13, 3, &m), FH_OK);
    CHECK_EQ_INT(m, FRAMES_MSG_COMMAND);
    CHECK_EQ_INT(frames_classify(0x13, 2, &m), FH_ERR_ID);

    struct fh_can_frame f;
    const struct frames_sensor s = { .tick = 0x3456, .pos_raw = -549755813888LL };
    CHECK_EQ_INT(frames_pack_sensor(&f, 2, &s), FH_OK);
    CHECK_EQ_INT(f.id, 0x22);
    CHECK_EQ_INT(f.dlc, 8);
    struct frames_sensor s2;
    CHECK_EQ_INT(frames_unpack_sensor(&f, 2, &s2), FH_OK);
    CHECK_EQ_INT(s2.tick, 0x3456);
    CHECK_EQ_INT(s2.pos_raw, -549755813888LL);
    CHECK_EQ_INT(frames_unpack_sensor(&f, 1, &s2), FH_ERR_ID);
    f.data[2] ^= 1u;   /* the lowest position bit: within any plausible step, caught by CRC */
    CHECK_EQ_INT(frames_unpack_sensor(&f, 2, &s2), FH_ERR_CRC);
    CHECK_EQ_INT(s2.tick, 0x3456);   /* untouched on failure */
    f.data[2] ^= 1u;
    f.dlc = 7;
    CHECK_EQ_INT(frames_unpack_sensor(&f, 2, &s2), FH_ERR_DLC);
    /* position difference keeps encoder resolution far from zero */
    CHECK_NEAR(frames_pos_delta_m(500000000123LL, 500000000000LL), 1.23e-9, 1e-15);

    /* telemetry saturates instead of wrapping; NaN encodes as 0 */
    const struct frames_telemetry_force tf = { .tick_lo = 1, .force_hat_n = 1e6f,
                                               .dist_hat_n = NAN };
    CHECK_EQ_INT(frames_pack_telemetry_force(&f, 1, &tf), FH_OK);
    struct frames_telemetry_force tf2;
    CHECK_EQ_INT(frames_unpack_telemetry_force(&f, 1, &tf2), FH_OK);
    CHECK(tf2.force_hat_n > 83.8f);
    CHECK(tf2.dist_hat_n == 0.0f);
    const struct frames_actuation a = { .tick = 9, .i_ref_a = -1e9f, .saturated = true, .state = 2 };
    CHECK_EQ_INT(frames_pack_actuation(&f, 1, &a), FH_OK);
    struct frames_actuation a2;
    CHECK_EQ_INT(frames_unpack_actuation(&f, 1, &a2), FH_OK);
    CHECK(a2.i_ref_a < -214.7f);
    CHECK_EQ_INT(a2.saturated, 1);
    CHECK_EQ_INT(a2.state, 2);
    const struct frames_status_counters sc = { .late = 5000000u, .missing = 1, .malformed = 2 };
    CHECK_EQ_INT(frames_pack_status_counters(&f, 1, &sc), FH_OK);
    struct frames_status_counters sc2;
    CHECK_EQ_INT(frames_unpack_status_counters(&f, 1, &sc2), FH_OK);
    CHECK_EQ_INT(sc2.late, FRAMES_COUNTER_MAX);
    CHECK_EQ_INT(sc2.missing, 1);
    const struct frames_command c = { .mode = 1, .clear_fault = true, .seq = 7, .force_cmd_n = 0.1f };
    CHECK_EQ_INT(frames_pack_command(&f, 1, &c), FH_OK);
    struct frames_command c2;
    CHECK_EQ_INT(frames_unpack_command(&f, 1, &c2), FH_OK);
    CHECK_EQ_INT(c2.mode, 1);
    CHECK_EQ_INT(c2.clear_fault, 1);
    CHECK_EQ_INT(c2.seq, 7);
    CHECK_NEAR(c2.force_cmd_n, 0.1, 1e-6);
    CHECK_EQ_INT(frames_pack_command(NULL, 1, &c), FH_ERR_INVAL);
}

int main(void)
{
    test_vectors();
    test_e2e_vectors();
    test_wrappers();
    return fh_test_done("test_frames");
}
