/* Rig state machine; see pj_rig.h and hardware/PROTOCOL.md. */
#include "pj_rig.h"

#include <math.h>
#include <string.h>

#include "pj_hal.h"
#include "pj_pwm.h"

static void send(pj_rig *rig, uint8_t type, const uint8_t *payload, size_t len) {
    uint8_t wire[PJ_MAX_ENCODED + 1];
    size_t n = pj_encode_frame(type, rig->seq++, pj_hal_micros(), payload, len, wire);
    pj_hal_uart_write(wire, n);
}

static void ack(pj_rig *rig, const pj_frame *f, uint8_t status) {
    uint8_t p[4];
    send(rig, PJ_ACK, p, pj_pack_ack(f->type, f->seq, status, p));
}

static void valve_off(pj_rig *rig) {
    pj_hal_set_pwm(0);
    rig->pressure = 0.0;
}

void pj_rig_init(pj_rig *rig) {
    memset(rig, 0, sizeof *rig);
    pj_splitter_init(&rig->split);
    rig->watchdog_periods = PJ_WATCHDOG_PERIODS;
    valve_off(rig);
    pj_hal_vent(1);
}

void pj_rig_fault(pj_rig *rig, uint8_t reason, float value) {
    uint8_t p[5];
    valve_off(rig);
    pj_hal_vent(1); /* the safe state: no air held in the muscle while nobody is in charge */
    rig->state = PJ_STATE_FAULTED;
    rig->fault = reason;
    send(rig, PJ_FAULT, p, pj_pack_fault(reason, value, p));
}

/* A limit as the host may send it back: the larger (or smaller) of the constant and its float32
 * INFO value, so -0.2 rad returned as -0.2000000029 is accepted. */
static double hi(double limit) { double f = (double)(float)limit; return f > limit ? f : limit; }
static double lo(double limit) { double f = (double)(float)limit; return f < limit ? f : limit; }

static int config_ok(const pj_config *c) {
    const double *v = &c->F0;
    for (int i = 0; i < PJ_CONFIG_FLOATS; i++)
        if (!isfinite(v[i])) return 0;
    return c->m > 0 && c->r > 0 && c->k > 0 && c->u_max > 0 && c->u_max <= hi(PJ_RIG_U_MAX) &&
           c->angle_min >= lo(PJ_RIG_ANGLE_MIN) && c->angle_max <= hi(PJ_RIG_ANGLE_MAX) &&
           c->angle_min < c->angle_max && c->xd > c->angle_min && c->xd < c->angle_max &&
           c->vel_max > 0 && c->vel_max <= hi(PJ_RIG_VEL_MAX) && c->g_min > 0 && c->n_samples >= 1 &&
           c->mode <= 1;
}

static void use_config(pj_rig *rig, const pj_config *c) {
    pj_smc_params *s = &rig->smc;
    rig->cfg = *c;
    s->F0 = c->F0; s->F1 = c->F1; s->K0 = c->K0; s->K1 = c->K1; s->B0 = c->B0; s->B1 = c->B1;
    s->m = c->m; s->r = c->r; s->FL = c->FL; s->M = c->M; s->L = c->L; s->g0 = c->g0;
    s->C1 = c->C1; s->C2 = c->C2; s->C3 = c->C3;
    s->k = c->k; s->xd = c->xd; s->u_max = c->u_max; s->g_min = c->g_min;
    rig->configured = 1;
}

static void send_info(pj_rig *rig) {
    pj_info info = {PJ_PROTOCOL_VERSION, PJ_FW_MAJOR, PJ_FW_MINOR, PJ_FW_PATCH, PJ_PERIOD_US,
                    (float)PJ_RIG_U_MAX, (float)PJ_RIG_ANGLE_MIN, (float)PJ_RIG_ANGLE_MAX,
                    (float)PJ_RIG_VEL_MAX, (float)pj_pressure_to_pwm(0.0, PJ_PWM_MAX), PJ_PWM_MAX,
                    PJ_CAP_HOST_MODE};
    uint8_t p[PJ_INFO_SIZE];
    send(rig, PJ_INFO, p, pj_pack_info(&info, p));
}

static void handle(pj_rig *rig, const pj_frame *f) {
    if (f->type == PJ_HELLO) { /* answered whatever the version, so a mismatch can be reported */
        send_info(rig);
        return;
    }
    if (f->version != PJ_PROTOCOL_VERSION) {
        ack(rig, f, PJ_FAULT_VERSION);
        return;
    }
    rig->idle_ticks = 0; /* a valid frame feeds the watchdog */
    switch (f->type) {
    case PJ_CONFIG: {
        pj_config c;
        if (rig->state == PJ_STATE_RUNNING) { ack(rig, f, PJ_FAULT_BAD_STATE); break; }
        if (pj_unpack_config(f->payload, f->payload_len, &c) != PJ_OK || !config_ok(&c)) {
            ack(rig, f, PJ_FAULT_BAD_CONFIG);
            break;
        }
        use_config(rig, &c);
        ack(rig, f, PJ_FAULT_NONE);
        break;
    }
    case PJ_ARM:
        if (!rig->configured || rig->state == PJ_STATE_RUNNING) { ack(rig, f, PJ_FAULT_BAD_STATE); break; }
        valve_off(rig);
        pj_hal_vent(0);
        rig->state = PJ_STATE_ARMED;
        rig->fault = PJ_FAULT_NONE;
        ack(rig, f, PJ_FAULT_NONE);
        break;
    case PJ_START:
        if (rig->state != PJ_STATE_ARMED) { ack(rig, f, PJ_FAULT_BAD_STATE); break; }
        rig->state = PJ_STATE_RUNNING;
        rig->index = 0;
        rig->host_index = 0;
        ack(rig, f, PJ_FAULT_NONE);
        break;
    case PJ_STOP:
        if (rig->state == PJ_STATE_RUNNING) rig->state = PJ_STATE_ARMED;
        valve_off(rig);
        ack(rig, f, PJ_FAULT_NONE);
        break;
    case PJ_VENT:
        valve_off(rig);
        pj_hal_vent(1);
        if (rig->state != PJ_STATE_FAULTED) rig->state = PJ_STATE_IDLE;
        ack(rig, f, PJ_FAULT_NONE);
        break;
    case PJ_HEARTBEAT: /* feeds the watchdog (above); the rig sends its own once per period */
        break;
    case PJ_PRESSURE: {
        uint32_t index;
        float u;
        if (rig->state != PJ_STATE_RUNNING || rig->cfg.mode != 1) break;
        if (pj_unpack_pressure(f->payload, f->payload_len, &index, &u) != PJ_OK) break;
        if (!isfinite(u) || u < 0.0f || u > (float)rig->cfg.u_max) {
            pj_rig_fault(rig, PJ_FAULT_PRESSURE_LIMIT, u);
            break;
        }
        pj_hal_set_pwm(pj_pressure_to_pwm(u, PJ_PWM_MAX)); /* applied on arrival */
        rig->pressure = u;
        rig->host_index = index + 1;
        break;
    }
    default:
        break;
    }
}

void pj_rig_feed(pj_rig *rig, const uint8_t *data, size_t n) {
    for (size_t i = 0; i < n; i++) {
        int len = pj_splitter_push(&rig->split, data[i]);
        if (len <= 0) continue;
        pj_frame f;
        if (pj_decode_frame(rig->split.buf, (size_t)len, &f) == PJ_OK) handle(rig, &f);
    }
}

void pj_rig_tick(pj_rig *rig) {
    double angle, velocity;
    int sensor = pj_hal_read_imu(&angle, &velocity);
    int live = rig->state == PJ_STATE_ARMED || rig->state == PJ_STATE_RUNNING;
    if (sensor == 0 && isfinite(angle) && isfinite(velocity)) {
        rig->angle = angle;
        rig->velocity = velocity;
    } else if (live) {
        pj_rig_fault(rig, PJ_FAULT_SENSOR, 0.0f);
        return;
    }
    if (rig->state == PJ_STATE_ARMED || rig->state == PJ_STATE_FAULTED) {
        /* Status once per period; the host answers each SAMPLE or HEARTBEAT with a frame, so the
         * watchdog follows the rig's clock, not the host's. */
        uint8_t hb[10];
        send(rig, PJ_HEARTBEAT, hb, pj_pack_heartbeat(rig->state, rig->fault, (float)rig->angle,
                                                   (float)rig->velocity, hb));
    }
    if (!live) return;
    if (++rig->idle_ticks >= rig->watchdog_periods) {
        pj_rig_fault(rig, PJ_FAULT_WATCHDOG, (float)rig->idle_ticks);
        return;
    }
    if (rig->state != PJ_STATE_RUNNING) return;
    if (angle < rig->cfg.angle_min || angle > rig->cfg.angle_max) {
        pj_rig_fault(rig, PJ_FAULT_ANGLE_LIMIT, (float)angle);
        return;
    }
    if (fabs(velocity) > rig->cfg.vel_max) {
        pj_rig_fault(rig, PJ_FAULT_VELOCITY_LIMIT, (float)velocity);
        return;
    }
    pj_sample s = {rig->index, (float)angle, (float)velocity, 0.0f, 0, 0};
    double u;
    if (rig->cfg.mode == 0) {
        pj_smc_out c = pj_smc_step(&rig->smc, angle, velocity);
        u = c.u;
        if (c.u_raw < 0 || c.u_raw > rig->smc.u_max) s.flags |= PJ_FLAG_SATURATED;
        if (c.singular) s.flags |= PJ_FLAG_SINGULAR;
    } else {
        if (rig->index > 0 && rig->host_index != rig->index) s.flags |= PJ_FLAG_HOST_LATE;
        u = rig->pressure; /* the host's last command, applied when it arrived */
    }
    s.pressure = (float)u;
    s.pwm = pj_pressure_to_pwm(s.pressure, PJ_PWM_MAX); /* from what SAMPLE says, as the host */
    rig->index++;
    if (rig->index >= rig->cfg.n_samples) s.flags |= PJ_FLAG_LAST;
    if (rig->cfg.mode == 0) {
        pj_hal_set_pwm(s.pwm);
        rig->pressure = u;
    }
    uint8_t p[PJ_SAMPLE_SIZE];
    send(rig, PJ_SAMPLE, p, pj_pack_sample(&s, p));
    if (s.flags & PJ_FLAG_LAST) {
        valve_off(rig);
        rig->state = PJ_STATE_ARMED;
    }
}
