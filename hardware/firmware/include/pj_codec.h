/* Protocol codec: CRC-16/CCITT-FALSE, COBS, frame header, message payloads (hardware/PROTOCOL.md).
 * Pure C99, no allocation: the same bytes as pamjax/hardware/_protocol.py, checked against
 * hardware/vectors/protocol_vectors.json by test/run_vectors.c. Message ids, payload sizes and
 * fields come from pj_wire.h, generated from pamjax/hardware/_wire.py: each message with a
 * payload has a struct pj_<name> of its fields and pj_pack_<name> / pj_unpack_<name>. */
#ifndef PJ_CODEC_H
#define PJ_CODEC_H

#include <stddef.h>
#include <stdint.h>

#include "pj_wire.h"

#define PJ_HEADER_SIZE 8u
#define PJ_CRC_SIZE 2u
#define PJ_MAX_FRAME 255u /* decoded: header + payload + crc */
#define PJ_MAX_PAYLOAD (PJ_MAX_FRAME - PJ_HEADER_SIZE - PJ_CRC_SIZE)
#define PJ_MAX_ENCODED (PJ_MAX_FRAME + PJ_MAX_FRAME / 254u + 1u) /* without the 0x00 delimiter */
#define PJ_MAX_WIRE (PJ_MAX_ENCODED + 1u)                         /* with it */

enum pj_decode_status {
    PJ_OK = 0, PJ_ERR_COBS = -1, PJ_ERR_SHORT = -2, PJ_ERR_CRC = -3, PJ_ERR_LENGTH = -4,
    PJ_ERR_OVERFLOW = -5
};

typedef struct {
    uint8_t version, type;
    uint16_t seq;
    uint32_t t_us;
    uint8_t payload[PJ_MAX_PAYLOAD];
    size_t payload_len;
} pj_frame;

/* One struct member per field kind of pj_wire.h. */
#define PJ_MEMBER_u8(name) uint8_t name;
#define PJ_MEMBER_u16(name) uint16_t name;
#define PJ_MEMBER_u32(name) uint32_t name;
#define PJ_MEMBER_f32(name) float name;
#define PJ_MEMBER_f64(name) double name;
#define PJ_MEMBER_s16(name) char name[16];
#define PJ_MEMBER_s24(name) char name[24];
#define PJ_MEMBER(kind, name) PJ_MEMBER_##kind(name)

/* X(lower, UPPER) for every message with a payload: its struct and codec functions. */
#define PJ_PAYLOAD_MESSAGES(X) X(info, INFO) X(config, CONFIG) X(sample, SAMPLE) \
    X(fault, FAULT) X(heartbeat, HEARTBEAT) X(ack, ACK) X(pressure, PRESSURE) X(build, BUILD)

#define PJ_DECLARE_MESSAGE(lower, UPPER)                                                     \
    typedef struct { PJ_##UPPER##_FIELDS(PJ_MEMBER) } pj_##lower;                              \
    /* Pack into out (cap bytes); returns PJ_<UPPER>_SIZE, or 0 if cap is too small. */        \
    size_t pj_pack_##lower(const pj_##lower *m, uint8_t *out, size_t cap);                     \
    /* Unpack a payload of exactly PJ_<UPPER>_SIZE bytes; PJ_OK or PJ_ERR_LENGTH. */           \
    int pj_unpack_##lower(const uint8_t *p, size_t len, pj_##lower *m);
PJ_PAYLOAD_MESSAGES(PJ_DECLARE_MESSAGE)


/* CONFIG's check: every field within PJ_CONFIG_BOUNDS, angle_min < xd < angle_max, K0 + k > 0,
 * and a valve map that pj_valve_map_ok accepts over [0, u_max] (pamjax.hardware._wire's
 * config_violations, the same rule). */
int pj_config_ok(const pj_config *c);

uint16_t pj_crc16(const uint8_t *data, size_t len);
/* COBS-encode len bytes into out (cap bytes, no delimiter); returns the encoded length, or 0 if
 * it would not fit (len + len / 254 + 1 bytes always do). */
size_t pj_cobs_encode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);
/* Decode; returns the decoded length or PJ_ERR_COBS / PJ_ERR_OVERFLOW (out holds cap bytes). */
int pj_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

/* Encode a frame with the delimiter into out (cap bytes; PJ_MAX_WIRE always do); returns the wire
 * length, or 0 for a payload over PJ_MAX_PAYLOAD or a cap too small. */
size_t pj_encode_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                       size_t payload_len, uint8_t *out, size_t cap);
/* Decode one COBS frame (delimiter stripped) into f; returns PJ_OK or a PJ_ERR_*. */
int pj_decode_frame(const uint8_t *in, size_t len, pj_frame *f);

/* Stream splitter: feed bytes, get a complete COBS frame (without delimiter) at each 0x00. */
typedef struct {
    uint8_t buf[PJ_MAX_ENCODED];
    size_t len;
    int overflow;
} pj_splitter;
void pj_splitter_init(pj_splitter *s);
/* Returns the frame length when byte completes a frame (frame in s->buf), -1 for a dropped
 * oversized frame, 0 otherwise. */
int pj_splitter_push(pj_splitter *s, uint8_t byte);

#endif
