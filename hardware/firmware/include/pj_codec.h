/* Protocol codec: CRC-16/CCITT-FALSE, COBS, frame header, message payloads (hardware/PROTOCOL.md).
 * Pure C99, no allocation: the same bytes as pamjax/hardware/_protocol.py, checked against
 * hardware/vectors/protocol_vectors.json by test/run_vectors.c. */
#ifndef PJ_CODEC_H
#define PJ_CODEC_H

#include <stddef.h>
#include <stdint.h>

#define PJ_PROTOCOL_VERSION 1u
#define PJ_HEADER_SIZE 8u
#define PJ_CRC_SIZE 2u
#define PJ_MAX_FRAME 255u /* decoded: header + payload + crc */
#define PJ_MAX_PAYLOAD (PJ_MAX_FRAME - PJ_HEADER_SIZE - PJ_CRC_SIZE)
#define PJ_MAX_ENCODED (PJ_MAX_FRAME + PJ_MAX_FRAME / 254u + 1u) /* without the 0x00 delimiter */

enum pj_type {
    PJ_HELLO = 0x01, PJ_INFO = 0x02, PJ_CONFIG = 0x03, PJ_ARM = 0x04, PJ_START = 0x05,
    PJ_SAMPLE = 0x06, PJ_STOP = 0x07, PJ_VENT = 0x08, PJ_FAULT = 0x09, PJ_HEARTBEAT = 0x0A,
    PJ_ACK = 0x0B, PJ_PRESSURE = 0x0C
};

enum pj_fault {
    PJ_FAULT_NONE = 0, PJ_FAULT_WATCHDOG = 1, PJ_FAULT_SENSOR = 2, PJ_FAULT_ANGLE_LIMIT = 3,
    PJ_FAULT_VELOCITY_LIMIT = 4, PJ_FAULT_PRESSURE_LIMIT = 5, PJ_FAULT_BAD_CONFIG = 6,
    PJ_FAULT_BAD_STATE = 7, PJ_FAULT_VERSION = 8
};

enum pj_decode_status {
    PJ_OK = 0, PJ_ERR_COBS = -1, PJ_ERR_SHORT = -2, PJ_ERR_CRC = -3, PJ_ERR_LENGTH = -4,
    PJ_ERR_OVERFLOW = -5
};

#define PJ_FLAG_SATURATED 0x01u
#define PJ_FLAG_SINGULAR 0x02u
#define PJ_FLAG_HOST_LATE 0x04u
#define PJ_FLAG_LAST 0x08u
#define PJ_CAP_HOST_MODE 0x01u

typedef struct {
    uint8_t version, type;
    uint16_t seq;
    uint32_t t_us;
    uint8_t payload[PJ_MAX_PAYLOAD];
    size_t payload_len;
} pj_frame;

/* CONFIG: the float64 fields in wire order, then n_samples (u32) and mode (u8). */
#define PJ_CONFIG_FLOATS 22
typedef struct {
    double F0, F1, K0, K1, B0, B1, m, r, FL, M, L, g0, C1, C2, C3, k, xd, u_max;
    double angle_min, angle_max, vel_max, g_min;
    uint32_t n_samples;
    uint8_t mode;
} pj_config;
#define PJ_CONFIG_SIZE (PJ_CONFIG_FLOATS * 8 + 4 + 1)

typedef struct {
    uint8_t protocol_version, fw_major, fw_minor, fw_patch;
    uint32_t period_us;
    float u_max, angle_min, angle_max, vel_max, pwm_at_zero;
    uint16_t pwm_max;
    uint8_t capabilities;
} pj_info;
#define PJ_INFO_SIZE 31

typedef struct {
    uint32_t index;
    float angle, velocity, pressure;
    uint16_t pwm;
    uint8_t flags;
} pj_sample;
#define PJ_SAMPLE_SIZE 19

uint16_t pj_crc16(const uint8_t *data, size_t len);
/* COBS-encode len bytes into out (no delimiter); returns the encoded length. out must hold
 * len + len / 254 + 1 bytes. */
size_t pj_cobs_encode(const uint8_t *in, size_t len, uint8_t *out);
/* Decode; returns the decoded length or PJ_ERR_COBS / PJ_ERR_OVERFLOW (out holds cap bytes). */
int pj_cobs_decode(const uint8_t *in, size_t len, uint8_t *out, size_t cap);

/* Encode a frame with the delimiter; returns the wire length (<= PJ_MAX_ENCODED + 1) or 0. */
size_t pj_encode_frame(uint8_t type, uint16_t seq, uint32_t t_us, const uint8_t *payload,
                       size_t payload_len, uint8_t *out);
/* Decode one COBS frame (delimiter stripped) into f; returns PJ_OK or a PJ_ERR_*. */
int pj_decode_frame(const uint8_t *in, size_t len, pj_frame *f);

size_t pj_pack_info(const pj_info *m, uint8_t *out);
size_t pj_pack_sample(const pj_sample *m, uint8_t *out);
size_t pj_pack_fault(uint8_t reason, float value, uint8_t *out);
size_t pj_pack_ack(uint8_t acked_type, uint16_t acked_seq, uint8_t status, uint8_t *out);
size_t pj_pack_heartbeat(uint8_t state, uint8_t fault, float angle, float velocity, uint8_t *out);
size_t pj_pack_config(const pj_config *m, uint8_t *out);
int pj_unpack_config(const uint8_t *p, size_t len, pj_config *m);
int pj_unpack_pressure(const uint8_t *p, size_t len, uint32_t *index, float *pressure);
int pj_unpack_sample(const uint8_t *p, size_t len, pj_sample *m);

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
