/* Protocol codec; see pj_codec.h. All multi-byte fields are little-endian on the wire. */
#include "pj_codec.h"

#include <string.h>

#include "pj_pwm.h"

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

size_t pj_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap) {
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    if (cap < len + len / 254u + 1u) return 0;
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

/* memcpy keeps the IEEE-754 bits; the STM32 and x86-64 are both little-endian. */
static void put_u8(uint8_t *p, uint8_t v) { p[0] = v; }
static void put_u16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static void put_u32(uint8_t *p, uint32_t v) {
    for (int i = 0; i < 4; i++) p[i] = (uint8_t)(v >> (8 * i));
}
static void put_f32(uint8_t *p, float v) { memcpy(p, &v, 4); }
static void put_f64(uint8_t *p, double v) { memcpy(p, &v, 8); }
static uint8_t get_u8(const uint8_t *p) { return p[0]; }
static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}
static float get_f32(const uint8_t *p) { float v; memcpy(&v, p, 4); return v; }
static double get_f64(const uint8_t *p) { double v; memcpy(&v, p, 8); return v; }

#define SIZE_u8 1u
#define SIZE_u16 2u
#define SIZE_u32 4u
#define SIZE_f32 4u
#define SIZE_f64 8u
#define SIZE_s16 16u
#define SIZE_s24 24u
/* Text fields: NUL-padded bytes, copied whole (the struct's array is the wire field). */
#define PUT_TEXT(kind, name) memcpy(out + o, m->name, SIZE_##kind);
#define GET_TEXT(kind, name) memcpy(m->name, p + o, SIZE_##kind);
#define PUT_NUM(kind, name) put_##kind(out + o, m->name);
#define GET_NUM(kind, name) m->name = get_##kind(p + o);
#define PUT_u8 PUT_NUM
#define PUT_u16 PUT_NUM
#define PUT_u32 PUT_NUM
#define PUT_f32 PUT_NUM
#define PUT_f64 PUT_NUM
#define PUT_s16 PUT_TEXT
#define PUT_s24 PUT_TEXT
#define GET_u8 GET_NUM
#define GET_u16 GET_NUM
#define GET_u32 GET_NUM
#define GET_f32 GET_NUM
#define GET_f64 GET_NUM
#define GET_s16 GET_TEXT
#define GET_s24 GET_TEXT
#define PUT(kind, name) PUT_##kind(kind, name) o += SIZE_##kind;
#define GET(kind, name) GET_##kind(kind, name) o += SIZE_##kind;

#define DEFINE_CODEC(lower, UPPER)                                                           \
    size_t pj_pack_##lower(const pj_##lower *m, uint8_t *out, size_t cap) {                 \
        size_t o = 0;                                                                         \
        if (cap < PJ_##UPPER##_SIZE) return 0;                                                \
        PJ_##UPPER##_FIELDS(PUT)                                                              \
        return o;                                                                             \
    }                                                                                         \
    int pj_unpack_##lower(const uint8_t *p, size_t len, pj_##lower *m) {                      \
        size_t o = 0;                                                                         \
        if (len != PJ_##UPPER##_SIZE) return PJ_ERR_LENGTH;                                   \
        PJ_##UPPER##_FIELDS(GET)                                                              \
        return PJ_OK;                                                                         \
    }
PJ_PAYLOAD_MESSAGES(DEFINE_CODEC)

size_t pj_encode_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                       size_t payload_len, uint8_t *out, size_t cap) {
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
    if (cap == 0) return 0;
    size_t m = pj_cobs_encode(body, n, out, cap - 1u);
    if (m == 0) return 0;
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

int pj_config_ok(const pj_config *c) {
    /* (double) v >= lo is false for NaN: a non-finite value is out of bounds. */
#define IN_BOUNDS(name, lo, hi) \
    if (!((double)c->name >= (lo) && (double)c->name <= (hi))) return 0;
    PJ_CONFIG_BOUNDS(IN_BOUNDS)
#undef IN_BOUNDS
    double valve[4] = {c->valve_c0, c->valve_c1, c->valve_c2, c->valve_c3};
    return c->angle_min < c->xd && c->xd < c->angle_max && c->K0 + c->k > 0 &&
           pj_valve_map_ok(valve, c->u_max, PJ_PWM_MAX);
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
