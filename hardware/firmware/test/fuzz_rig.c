/* Fuzz the rig firmware's core on the host HAL, built with AddressSanitizer and UBSan
 * (`make fuzz`): random bytes, random valid frames (CONFIGs whose fields are drawn across and
 * past their bounds, NaN and infinities included, PRESSUREs, every command), random IMU readings
 * and failures, ticks in between. After every step: every byte the rig wrote decodes into known
 * frames; a FAULTED rig has its exhaust open; a rig not running drives the valve map's 0 kPa;
 * SAMPLE pressures are finite and within [0, u_max].
 * Usage: fuzz_rig ITERATIONS [SEED] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hal_host.h"
#include "pj_codec.h"
#include "pj_pwm.h"
#include "pj_rig.h"

static uint64_t rng = 88172645463325252ull;
static uint64_t next(void) {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}
static double uniform(void) { return (double)(next() >> 11) * 0x1.0p-53; }

static double wild(double lo, double hi) {
    switch (next() % 96) { /* mostly in range, so that runs happen; sometimes anything */
    case 0: return NAN;
    case 1: return (next() & 1) ? HUGE_VAL : -HUGE_VAL;
    case 2: return (next() & 1) ? 1e308 : 1e-300;
    case 3: return lo;
    case 4: return hi;
    default: return lo + (hi - lo) * uniform();
    }
}

static pj_config random_config(void) {
    pj_config c;
    memset(&c, 0, sizeof c);
    c.F0 = wild(-50, 50); c.F1 = wild(1, 400); c.K0 = wild(0, 100); c.K1 = wild(0, 5);
    c.B0 = wild(0, 40); c.B1 = wild(0, 20); c.m = wild(1, 30); c.r = wild(1, 10); c.FL = wild(0, 30);
    c.M = wild(0, 1); c.L = wild(0, 2); c.g0 = wild(0, 10); c.C1 = wild(0, 10); c.C2 = wild(0, 400);
    c.C3 = wild(0, 10); c.k = wild(1, 8000); c.xd = wild(0.1, 3); c.u_max = wild(1, 200);
    c.angle_min = wild(-0.2, 0); c.angle_max = wild(2, 4.012); c.vel_max = wild(1, 40);
    c.g_min = wild(1e-9, 1e-3); c.watchdog_s = wild(0.07, 5); c.valve_c0 = wild(0, 1000);
    c.valve_c1 = wild(-10, 10); c.valve_c2 = wild(-0.1, 0.1); c.valve_c3 = wild(-1e-3, 1e-3);
    c.n_samples = (uint32_t)(next() % 300); c.mode = (uint8_t)(next() % 3);
    if (next() % 4) { /* usually a good map: linear or inverted linear over [0, u_max] */
        double slope = 999.0 / c.u_max;
        c.valve_c0 = (next() & 1) ? 0.0 : 999.0, c.valve_c1 = c.valve_c0 > 0 ? -slope : slope;
        c.valve_c2 = c.valve_c3 = 0.0;
    }
    return c;
}

static void send(pj_rig *rig, uint8_t type, const uint8_t *payload, size_t n) {
    uint8_t wire[PJ_MAX_WIRE];
    size_t w = pj_encode_frame(type, (uint16_t)next(), 0, payload, n, wire, sizeof wire);
    pj_rig_feed(rig, wire, w);
}

static int failures;
static long samples, faults, accepted; /* what the fuzzing reached */
static void fail(const char *what, long i) {
    if (failures++ < 10) printf("FAIL %s at iteration %ld\n", what, i);
}

/* Everything the rig wrote decodes, and SAMPLEs carry a finite pressure within [0, u_max]. */
static void check_output(const pj_rig *rig, long i) {
    pj_splitter s;
    pj_splitter_init(&s);
    for (size_t k = 0; k < hal_host.tx_len; k++) {
        int n = pj_splitter_push(&s, hal_host.tx[k]);
        if (n == 0) continue;
        pj_frame f;
        if (n < 0 || pj_decode_frame(s.buf, (size_t)n, &f) != PJ_OK) { fail("undecodable output", i); continue; }
        if (f.type < PJ_INFO || f.type > PJ_BUILD) fail("unknown frame type", i);
        pj_sample m;
        samples += f.type == PJ_SAMPLE;
        faults += f.type == PJ_FAULT;
        accepted += f.type == PJ_ACK && f.payload[0] == PJ_CONFIG && f.payload[3] == 0;
        if (f.type == PJ_SAMPLE && pj_unpack_sample(f.payload, f.payload_len, &m) == PJ_OK &&
            !(m.pressure >= 0.0f && m.pressure <= (float)rig->cfg.u_max))
            fail("SAMPLE pressure outside [0, u_max]", i);
    }
    hal_host.tx_len = 0;
}

int main(int argc, char **argv) {
    long n = argc > 1 ? strtol(argv[1], NULL, 10) : 100000;
    if (argc > 2) rng = strtoull(argv[2], NULL, 10) | 1u;
    pj_rig rig;
    memset(&hal_host, 0, sizeof hal_host);
    pj_rig_init(&rig);
    for (long i = 0; i < n; i++) {
        uint8_t buf[PJ_MAX_WIRE + 8];
        size_t len;
        switch (next() % 10) {
        case 0: /* raw bytes, zeros likely */
            len = next() % sizeof buf;
            for (size_t k = 0; k < len; k++) buf[k] = (next() % 4) ? (uint8_t)next() : 0;
            pj_rig_feed(&rig, buf, len);
            break;
        case 1: case 2: {
            pj_config c = random_config();
            uint8_t p[PJ_CONFIG_SIZE];
            send(&rig, PJ_CONFIG, p, pj_pack_config(&c, p, sizeof p));
            break;
        }
        case 3: {
            pj_pressure m = {(uint32_t)(next() % 300), (float)wild(-10, 250)};
            uint8_t p[PJ_PRESSURE_SIZE];
            send(&rig, PJ_PRESSURE, p, pj_pack_pressure(&m, p, sizeof p));
            break;
        }
        case 4: {
            static const uint8_t cmds[] = {PJ_HELLO, PJ_ARM, PJ_START, PJ_STOP, PJ_VENT, PJ_HEARTBEAT};
            send(&rig, cmds[next() % sizeof cmds], NULL, 0);
            break;
        }
        case 5: /* a payload of the wrong length for a random type */
            len = next() % 64;
            for (size_t k = 0; k < len; k++) buf[k] = (uint8_t)next();
            send(&rig, (uint8_t)(next() % 16), buf, len);
            break;
        default:
            hal_host.angle = wild(-0.5, 4.5);
            hal_host.velocity = wild(-50, 50);
            hal_host.imu_fail = next() % 50 == 0;
            hal_host.now_us += 35000;
            pj_rig_tick(&rig);
            break;
        }
        check_output(&rig, i);
        if (rig.state == PJ_STATE_FAULTED && !hal_host.vent) fail("faulted with the exhaust closed", i);
        if (rig.state != PJ_STATE_RUNNING && hal_host.pwm != pj_valve_pwm(rig.valve, 0.0, PJ_PWM_MAX))
            fail("not running, valve not at 0 kPa", i);
    }
    printf("%ld iterations: %ld CONFIGs accepted, %ld SAMPLEs, %ld FAULTs; %d failures\n", n,
           accepted, samples, faults, failures);
    return failures ? 1 : 0;
}
