/* Protocol codec; see pj_codec.h. All multi-byte fields are little-endian on the wire. */
#include "pj_codec.h"

#include <string.h>

uint16_t pj_crc16(const uint8_t *data, size_t len) {
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (int b = 0; b < 8; b++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

size_t pj_cobs_encode(const uint8_t *in, size_t len, uint8_t *out) {
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < len; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

int pj_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap) {
    size_t i = 0, o = 0;
    if (len == 0) return PJ_ERR_COBS;
    while (i < len) {
        uint8_t code = in[i];
        if (code == 0 || i + code > len) return PJ_ERR_COBS;
        for (size_t j = i + 1; j < i + code; j++) {
            if (in[j] == 0) return PJ_ERR_COBS;
            if (o >= cap) return PJ_ERR_OVERFLOW;
            out[o++] = in[j];
        }
        i += code;
        if (code != 0xFF && i < len) {
            if (o >= cap) return PJ_ERR_OVERFLOW;
            out[o++] = 0;
        }
    }
    return (int)o;
}

static void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put_u32(uint8_t *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
/* memcpy keeps the IEEE-754 bits; the STM32 and x86-64 are both little-endian. */
static void put_f32(uint8_t *p, float v) { memcpy(p, &v, 4); }
static void put_f64(uint8_t *p, double v) { memcpy(p, &v, 8); }
static float get_f32(const uint8_t *p) { float v; memcpy(&v, p, 4); return v; }
static double get_f64(const uint8_t *p) { double v; memcpy(&v, p, 8); return v; }

size_t pj_encode_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                       size_t payload_len, uint8_t *out) {
    uint8_t body[PJ_MAX_FRAME];
    if (payload_len > PJ_MAX_PAYLOAD) return 0;
    body[0] = PJ_PROTOCOL_VERSION;
    body[1] = type;
    put_u16(body + 2, seq);
    put_u32(body + 4, t_us);
    if (payload_len) memcpy(body + PJ_HEADER_SIZE, payload, payload_len);
    size_t n = PJ_HEADER_SIZE + payload_len;
    put_u16(body + n, pj_crc16(body, n));
    n += PJ_CRC_SIZE;
    size_t m = pj_cobs_encode(body, n, out);
    out[m++] = 0;
    return m;
}

int pj_decode_frame(const uint8_t *in, size_t len, pj_frame *f) {
    uint8_t body[PJ_MAX_FRAME];
    int n = pj_cobs_decode(in, len, body, sizeof body);
    if (n < 0) return n;
    if ((size_t)n < PJ_HEADER_SIZE + PJ_CRC_SIZE) return PJ_ERR_SHORT;
    if (pj_crc16(body, (size_t)n - PJ_CRC_SIZE) != get_u16(body + n - PJ_CRC_SIZE)) return PJ_ERR_CRC;
    f->version = body[0];
    f->type = body[1];
    f->seq = get_u16(body + 2);
    f->t_us = get_u32(body + 4);
    f->payload_len = (size_t)n - PJ_HEADER_SIZE - PJ_CRC_SIZE;
    memcpy(f->payload, body + PJ_HEADER_SIZE, f->payload_len);
    return PJ_OK;
}

size_t pj_pack_info(const pj_info *m, uint8_t *out) {
    out[0] = m->protocol_version; out[1] = m->fw_major; out[2] = m->fw_minor; out[3] = m->fw_patch;
    put_u32(out + 4, m->period_us);
    put_f32(out + 8, m->u_max);
    put_f32(out + 12, m->angle_min);
    put_f32(out + 16, m->angle_max);
    put_f32(out + 20, m->vel_max);
    put_f32(out + 24, m->pwm_at_zero);
    put_u16(out + 28, m->pwm_max);
    out[30] = m->capabilities;
    return 31;
}

size_t pj_pack_sample(const pj_sample *m, uint8_t *out) {
    put_u32(out, m->index);
    put_f32(out + 4, m->angle);
    put_f32(out + 8, m->velocity);
    put_f32(out + 12, m->pressure);
    put_u16(out + 16, m->pwm);
    out[18] = m->flags;
    return PJ_SAMPLE_SIZE;
}

int pj_unpack_sample(const uint8_t *p, size_t len, pj_sample *m) {
    if (len != PJ_SAMPLE_SIZE) return PJ_ERR_LENGTH;
    m->index = get_u32(p);
    m->angle = get_f32(p + 4);
    m->velocity = get_f32(p + 8);
    m->pressure = get_f32(p + 12);
    m->pwm = get_u16(p + 16);
    m->flags = p[18];
    return PJ_OK;
}

size_t pj_pack_fault(uint8_t reason, float value, uint8_t *out) {
    out[0] = reason;
    put_f32(out + 1, value);
    return 5;
}

size_t pj_pack_ack(uint8_t acked_type, uint16_t acked_seq, uint8_t status, uint8_t *out) {
    out[0] = acked_type;
    put_u16(out + 1, acked_seq);
    out[3] = status;
    return 4;
}

size_t pj_pack_heartbeat(uint8_t state, uint8_t fault, float angle, float velocity, uint8_t *out) {
    out[0] = state;
    out[1] = fault;
    put_f32(out + 2, angle);
    put_f32(out + 6, velocity);
    return 10;
}

#define CONFIG_FIELDS(X) X(F0) X(F1) X(K0) X(K1) X(B0) X(B1) X(m) X(r) X(FL) X(M) X(L) X(g0) \
    X(C1) X(C2) X(C3) X(k) X(xd) X(u_max) X(angle_min) X(angle_max) X(vel_max) X(g_min)

size_t pj_pack_config(const pj_config *m, uint8_t *out) {
    size_t o = 0;
#define PUT(name) put_f64(out + o, m->name); o += 8;
    CONFIG_FIELDS(PUT)
#undef PUT
    put_u32(out + o, m->n_samples);
    out[o + 4] = m->mode;
    return o + 5;
}

int pj_unpack_config(const uint8_t *p, size_t len, pj_config *m) {
    size_t o = 0;
    if (len != PJ_CONFIG_SIZE) return PJ_ERR_LENGTH;
#define GET(name) m->name = get_f64(p + o); o += 8;
    CONFIG_FIELDS(GET)
#undef GET
    m->n_samples = get_u32(p + o);
    m->mode = p[o + 4];
    return PJ_OK;
}

int pj_unpack_pressure(const uint8_t *p, size_t len, uint32_t *index, float *pressure) {
    if (len != 8) return PJ_ERR_LENGTH;
    *index = get_u32(p);
    *pressure = get_f32(p + 4);
    return PJ_OK;
}

void pj_splitter_init(pj_splitter *s) { s->len = 0; s->overflow = 0; }

int pj_splitter_push(pj_splitter *s, uint8_t byte) {
    if (byte == 0) {
        int n = s->overflow ? -1 : (int)s->len;
        s->len = 0;
        s->overflow = 0;
        return n;
    }
    if (s->len >= sizeof s->buf) s->overflow = 1;
    else s->buf[s->len++] = byte;
    return 0;
}
