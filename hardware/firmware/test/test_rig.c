/* State-machine tests of the rig firmware on the host HAL: handshake, a run, the watchdog
 * (three silent periods -> valve 0 and a latched fault until ARM), the limits and the sensor. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hal_host.h"
#include "pj_codec.h"
#include "pj_pwm.h"
#include "pj_rig.h"

static int checks, failures;
#define CHECK(cond)                                                        \
    do {                                                                   \
        checks++;                                                          \
        if (!(cond)) {                                                     \
            failures++;                                                    \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);         \
        }                                                                  \
    } while (0)

static uint16_t host_seq;

static void send(pj_rig *rig, uint8_t type, const uint8_t *payload, size_t n) {
    uint8_t wire[PJ_MAX_ENCODED + 1];
    size_t w = pj_encode_frame(type, host_seq++, 0, payload, n, wire);
    pj_rig_feed(rig, wire, w);
}

/* Decode every frame the rig wrote since the last call; return the count of `type`. */
static int received(uint8_t type, pj_frame *last) {
    int count = 0;
    pj_splitter s;
    pj_splitter_init(&s);
    for (size_t i = 0; i < hal_host.tx_len; i++) {
        int n = pj_splitter_push(&s, hal_host.tx[i]);
        pj_frame f;
        if (n > 0 && pj_decode_frame(s.buf, (size_t)n, &f) == PJ_OK && f.type == type) {
            count++;
            if (last) *last = f;
        }
    }
    hal_host.tx_len = 0;
    return count;
}

static pj_config config(void) {
    pj_config c = {15, 200, 40, 2, 20, 9, 15, 5, 15, 0, 1, 9.81, 3, 250, 4.5, 300, 0.877, 200,
                   -0.2, 4.0, 40.0, 1e-6, 5, 0};
    return c;
}

static void configure_and_arm(pj_rig *rig, pj_config c) {
    uint8_t p[PJ_CONFIG_SIZE];
    send(rig, PJ_CONFIG, p, pj_pack_config(&c, p));
    send(rig, PJ_ARM, NULL, 0);
}

int main(void) {
    pj_rig rig;
    pj_frame f;
    memset(&hal_host, 0, sizeof hal_host);
    pj_rig_init(&rig);
    CHECK(hal_host.vent == 1 && hal_host.pwm == 0);

    /* A v2 HELLO is still answered by INFO (v1), so the host can report the mismatch. */
    uint8_t wire[64];
    size_t w;
    uint8_t body[10] = {2, PJ_HELLO, 0, 0, 0, 0, 0, 0};
    uint16_t crc = pj_crc16(body, 8);
    body[8] = (uint8_t)crc;
    body[9] = (uint8_t)(crc >> 8);
    w = pj_cobs_encode(body, 10, wire);
    wire[w++] = 0;
    pj_rig_feed(&rig, wire, w);
    CHECK(received(PJ_INFO, &f) == 1 && f.payload[0] == PJ_PROTOCOL_VERSION && f.payload_len == PJ_INFO_SIZE);

    /* START before CONFIG/ARM is rejected. */
    send(&rig, PJ_START, NULL, 0);
    CHECK(received(PJ_ACK, &f) == 1 && f.payload[3] == PJ_FAULT_BAD_STATE);

    /* A bad CONFIG (angle limit beyond the rig's range) is rejected. */
    pj_config bad = config();
    bad.angle_max = 10.0;
    uint8_t p[PJ_CONFIG_SIZE];
    send(&rig, PJ_CONFIG, p, pj_pack_config(&bad, p));
    CHECK(received(PJ_ACK, &f) == 1 && f.payload[3] == PJ_FAULT_BAD_CONFIG);

    /* A run of 5 samples: SMC pressure, PWM from the polynomial, LAST flag, valve 0 at the end. */
    configure_and_arm(&rig, config());
    CHECK(received(PJ_ACK, NULL) == 2 && rig.state == PJ_STATE_ARMED && hal_host.vent == 0);
    send(&rig, PJ_START, NULL, 0);
    received(PJ_ACK, NULL);
    for (int i = 0; i < 5; i++) {
        hal_host.angle = 0.1f * (float)i;
        hal_host.velocity = 1.0f;
        pj_rig_tick(&rig);
        pj_sample s;
        CHECK(received(PJ_SAMPLE, &f) == 1 && pj_unpack_sample(f.payload, f.payload_len, &s) == PJ_OK);
        CHECK(s.index == (uint32_t)i && s.pwm == pj_pressure_to_pwm(s.pressure, PJ_PWM_MAX));
        CHECK(s.pressure >= 0 && s.pressure <= 200);
        CHECK(((s.flags & PJ_FLAG_LAST) != 0) == (i == 4));
        send(&rig, PJ_HEARTBEAT, NULL, 0); /* the host answers every SAMPLE */
    }
    CHECK(rig.state == PJ_STATE_ARMED && hal_host.pwm == 0);
    /* Armed and idle: one HEARTBEAT (status) per period. */
    pj_rig_tick(&rig);
    CHECK(received(PJ_HEARTBEAT, &f) == 1 && f.payload[0] == PJ_STATE_ARMED);
    send(&rig, PJ_HEARTBEAT, NULL, 0);

    /* Watchdog: two silent periods are fine, the third latches a fault with the valve at 0. */
    send(&rig, PJ_START, NULL, 0);
    received(PJ_ACK, NULL);
    pj_rig_tick(&rig);
    pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, NULL) == 0 && rig.state == PJ_STATE_RUNNING);
    pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, &f) == 1 && f.payload[0] == PJ_FAULT_WATCHDOG);
    CHECK(rig.state == PJ_STATE_FAULTED && hal_host.pwm == 0 && hal_host.vent == 1);
    send(&rig, PJ_START, NULL, 0); /* latched: START refused until ARM */
    CHECK(received(PJ_ACK, &f) == 1 && f.payload[3] == PJ_FAULT_BAD_STATE);
    send(&rig, PJ_ARM, NULL, 0);
    CHECK(received(PJ_ACK, &f) == 1 && f.payload[3] == 0 && rig.state == PJ_STATE_ARMED);
    CHECK(hal_host.vent == 0); /* ARM closes the exhaust again */

    /* A board that runs faster than real time scales the watchdog: 4 periods, not 3. */
    rig.watchdog_periods = 4;
    send(&rig, PJ_START, NULL, 0);
    received(PJ_ACK, NULL);
    for (int i = 0; i < 3; i++) pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, NULL) == 0 && rig.state == PJ_STATE_RUNNING);
    pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, &f) == 1 && f.payload[0] == PJ_FAULT_WATCHDOG);
    rig.watchdog_periods = PJ_WATCHDOG_PERIODS;
    send(&rig, PJ_ARM, NULL, 0);
    received(PJ_ACK, NULL);

    /* Angle limit. */
    send(&rig, PJ_START, NULL, 0);
    received(PJ_ACK, NULL);
    hal_host.angle = 4.5f;
    pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, &f) == 1 && f.payload[0] == PJ_FAULT_ANGLE_LIMIT && hal_host.pwm == 0 &&
          hal_host.vent == 1);

    /* Sensor failure while armed. */
    hal_host.angle = 0.0f;
    send(&rig, PJ_ARM, NULL, 0);
    hal_host.imu_fail = 1;
    pj_rig_tick(&rig);
    CHECK(received(PJ_FAULT, &f) == 1 && f.payload[0] == PJ_FAULT_SENSOR);
    hal_host.imu_fail = 0;

    /* Host-in-the-loop: PRESSURE applied on arrival; an out-of-range one trips the limit. */
    pj_config hc = config();
    hc.mode = 1;
    configure_and_arm(&rig, hc);
    send(&rig, PJ_START, NULL, 0);
    received(PJ_ACK, NULL);
    pj_rig_tick(&rig);
    uint8_t pp[8] = {0, 0, 0, 0};
    float u = 120.0f;
    memcpy(pp + 4, &u, 4);
    send(&rig, PJ_PRESSURE, pp, 8);
    CHECK(hal_host.pwm == pj_pressure_to_pwm(120.0, PJ_PWM_MAX));
    pj_rig_tick(&rig);
    pj_sample s;
    CHECK(received(PJ_SAMPLE, &f) == 2 && pj_unpack_sample(f.payload, f.payload_len, &s) == PJ_OK &&
          s.pressure == 120.0f && !(s.flags & PJ_FLAG_HOST_LATE));
    u = 500.0f;
    memcpy(pp + 4, &u, 4);
    send(&rig, PJ_PRESSURE, pp, 8);
    CHECK(received(PJ_FAULT, &f) == 1 && f.payload[0] == PJ_FAULT_PRESSURE_LIMIT && hal_host.pwm == 0);

    /* VENT opens the exhaust. */
    send(&rig, PJ_VENT, NULL, 0);
    CHECK(hal_host.vent == 1 && hal_host.pwm == 0);

    printf("%d checks, %d failures\n", checks, failures);
    return failures ? 1 : 0;
}
