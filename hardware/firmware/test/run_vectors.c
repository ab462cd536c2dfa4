/* Checks the C codec, SMC step and PWM map against hardware/vectors/protocol_vectors.json
 * (generated and checked by the Python side too). Usage: run_vectors FILE.json
 * Prints one line per failure and a summary; exit status 0 only if every vector passes. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_min.h"
#include "pj_codec.h"
#include "pj_pwm.h"
#include "pj_smc.h"

static int checks, failures;

static void check(int ok, const char *what, int i) {
    checks++;
    if (!ok) {
        failures++;
        printf("FAIL %s [%d]\n", what, i);
    }
}

static int close_to(double a, double b) { return fabs(a - b) <= 1e-9 * fmax(1.0, fabs(b)); }

static void crc_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "crc")->child; v; v = v->next, i++) {
        unsigned char data[1024];
        int n = json_hex(v, "data", data, sizeof data);
        check(n >= 0 && pj_crc16(data, (size_t)n) == (uint16_t)json_num(v, "crc"), "crc", i);
    }
}

static void cobs_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "cobs")->child; v; v = v->next, i++) {
        unsigned char raw[1024], enc[1100], out[1100], back[1024];
        int n = json_hex(v, "raw", raw, sizeof raw), m = json_hex(v, "encoded", enc, sizeof enc);
        size_t k = pj_cobs_encode(raw, (size_t)n, out, sizeof out);
        check(k == (size_t)m && !memcmp(out, enc, k), "cobs encode", i);
        check(n == 0 || pj_cobs_encode(raw, (size_t)n, out, (size_t)n) == 0, "cobs encode capacity", i);
        int d = pj_cobs_decode(enc, (size_t)m, back, sizeof back);
        check(d == n && !memcmp(back, raw, (size_t)n), "cobs decode", i);
    }
}

/* A message's fields from the vector's JSON object, by the X-macro of pj_wire.h. */
#define FILL_NUM(kind, name) m.name = json_num(fields, #name);
#define FILL_TEXT(kind, name)                                                  \
    {                                                                          \
        jnode *t = json_get(fields, #name);                                    \
        memcpy(m.name, t->str, t->len < sizeof m.name ? t->len : sizeof m.name); \
    }
#define FILL_u8 FILL_NUM
#define FILL_u16 FILL_NUM
#define FILL_u32 FILL_NUM
#define FILL_f32 FILL_NUM
#define FILL_f64 FILL_NUM
#define FILL_s16 FILL_TEXT
#define FILL_s24 FILL_TEXT
#define FILL(kind, name) FILL_##kind(kind, name)

/* Pack the vector's fields (must give its payload), unpack its payload and pack that again (must
 * give the same bytes), and refuse a buffer one byte short. */
#define CHECK_MESSAGE(lower, UPPER)                                                              \
    if (type == PJ_##UPPER && n > 0) {                                                           \
        pj_##lower m, back;                                                                      \
        unsigned char again[PJ_MAX_PAYLOAD];                                                     \
        memset(&m, 0, sizeof m);                                                                 \
        PJ_##UPPER##_FIELDS(FILL)                                                                \
        plen = pj_pack_##lower(&m, packed, sizeof packed);                                       \
        check(pj_unpack_##lower(payload, (size_t)n, &back) == PJ_OK &&                           \
                  pj_pack_##lower(&back, again, sizeof again) == (size_t)n &&                    \
                  !memcmp(again, payload, (size_t)n),                                            \
              "payload unpack " #lower, i);                                                      \
        check(pj_pack_##lower(&m, packed, PJ_##UPPER##_SIZE - 1u) == 0, "pack capacity", i);      \
        check(pj_unpack_##lower(payload, (size_t)n - 1u, &back) == PJ_ERR_LENGTH, "unpack length", i); \
    }

static void frame_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "frames")->child; v; v = v->next, i++) {
        unsigned char payload[PJ_MAX_PAYLOAD], wire[PJ_MAX_WIRE], out[PJ_MAX_WIRE];
        int n = json_hex(v, "payload", payload, sizeof payload);
        int w = json_hex(v, "wire", wire, sizeof wire);
        uint8_t type = (uint8_t)json_num(v, "type_code");
        uint16_t seq = (uint16_t)json_num(v, "seq");
        uint32_t t_us = (uint32_t)json_num(v, "t_us");
        size_t k = pj_encode_frame(type, seq, t_us, payload, (size_t)n, out, sizeof out);
        check(k == (size_t)w && !memcmp(out, wire, k), "frame encode", i);
        check(pj_encode_frame(type, seq, t_us, payload, (size_t)n, out, k - 1u) == 0,
              "frame encode capacity", i);
        pj_frame f;
        int st = pj_decode_frame(wire, (size_t)w - 1, &f);
        check(st == PJ_OK && f.type == type && f.seq == seq && f.t_us == t_us &&
                  f.payload_len == (size_t)n && !memcmp(f.payload, payload, (size_t)n),
              "frame decode", i);
        jnode *fields = json_get(v, "fields");
        unsigned char packed[PJ_MAX_PAYLOAD];
        size_t plen = 0;
        PJ_PAYLOAD_MESSAGES(CHECK_MESSAGE)
        check(plen == (size_t)n && !memcmp(packed, payload, plen), "payload pack", i);
    }
}

/* Set CONFIG field `key` (len bytes) to v; 0 for an unknown name. */
static int set_field(pj_config *c, const char *key, size_t len, double v) {
#define SET(kind, name) \
    if (len == sizeof #name - 1 && !memcmp(key, #name, len)) { c->name = v; return 1; }
    PJ_CONFIG_FIELDS(SET)
#undef SET
    return 0;
}

/* CONFIGs the Python side accepts or refuses (pamjax.hardware._wire.config_violations): the
 * firmware's pj_config_ok must say the same of each. A case is `base` with changes
 * "name=<float64 bits, hex, big-endian>;...". */
static void config_vectors(jnode *root) {
    jnode *cases = json_get(root, "configs"), *ok = json_get(cases, "ok");
    unsigned char base[PJ_MAX_PAYLOAD];
    int n = json_hex(cases, "base", base, sizeof base), i = 0;
    pj_config c0;
    check(pj_unpack_config(base, (size_t)n, &c0) == PJ_OK && pj_config_ok(&c0), "config base", 0);
    for (jnode *v = json_get(cases, "changes")->child; v; v = v->next, i++) {
        pj_config c = c0;
        int known = 1;
        for (size_t at = 0; at < v->len;) {
            const char *key = v->str + at, *eq = memchr(key, '=', v->len - at);
            if (!eq || (size_t)(eq - v->str) + 17 > v->len) { known = 0; break; }
            char hex[17];
            memcpy(hex, eq + 1, 16);
            hex[16] = 0;
            uint64_t bits = strtoull(hex, NULL, 16);
            double value;
            memcpy(&value, &bits, 8);
            known &= set_field(&c, key, (size_t)(eq - key), value);
            at = (size_t)(eq - v->str) + 18; /* past the hex and the ';' */
        }
        check(known && (size_t)i < ok->len && pj_config_ok(&c) == (ok->str[i] == '1'), "config check", i);
    }
}

static void bad_frame_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "bad_frames")->child; v; v = v->next, i++) {
        unsigned char wire[2048];
        int w = json_hex(v, "encoded", wire, sizeof wire);
        pj_frame f;
        check(w >= 0 && pj_decode_frame(wire, (size_t)w, &f) != PJ_OK, "bad frame rejected", i);
    }
}

static void smc_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "smc")->child; v; v = v->next, i++) {
        jnode *q = json_get(v, "params");
        pj_smc_params p = {json_num(q, "F0"), json_num(q, "F1"), json_num(q, "K0"), json_num(q, "K1"),
                           json_num(q, "B0"), json_num(q, "B1"), json_num(q, "m"), json_num(q, "r"),
                           json_num(q, "FL"), json_num(q, "M"), json_num(q, "L"), json_num(q, "g0"),
                           json_num(q, "C1"), json_num(q, "C2"), json_num(q, "C3"), json_num(q, "k"),
                           json_num(q, "xd"), json_num(q, "u_max"), json_num(q, "g_min")};
        pj_smc_out out = pj_smc_step(&p, json_num(v, "x1"), json_num(v, "x2"));
        int singular = json_get(v, "singular")->num != 0;
        check(close_to(out.u, json_num(v, "u")) && close_to(out.u_raw, json_num(v, "u_raw")) &&
                  out.singular == singular,
              "smc", i);
        if (failures && !close_to(out.u, json_num(v, "u")))
            printf("  smc [%d]: C u=%.17g u_raw=%.17g, vector u=%.17g u_raw=%.17g\n", i, out.u,
                   out.u_raw, json_num(v, "u"), json_num(v, "u_raw"));
    }
}

static void read_list(jnode *v, const char *key, double *out, int cap) {
    int j = 0;
    for (jnode *e = json_get(v, key)->child; e && j < cap; e = e->next) out[j++] = e->num;
}

/* Each map: its PWM at each pressure, and whether the rig accepts it over each u_max. */
static void pwm_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "valve_maps")->child; v; v = v->next, i++) {
        double c[4], p[16], pwm[16], u[16];
        jnode *ok = json_get(v, "ok");
        read_list(v, "coeffs", c, 4);
        read_list(v, "pressures", p, 16);
        read_list(v, "pwm", pwm, 16);
        read_list(v, "u_max", u, 16);
        int np = 0, nu = 0;
        for (jnode *e = json_get(v, "pressures")->child; e; e = e->next) np++;
        for (jnode *e = json_get(v, "u_max")->child; e; e = e->next) nu++;
        for (int j = 0; j < np && j < 16; j++)
            check(pj_valve_pwm(c, p[j], PJ_PWM_MAX) == (uint16_t)pwm[j], "pwm", i);
        for (int j = 0; j < nu && j < 16; j++)
            check(pj_valve_map_ok(c, u[j], PJ_PWM_MAX) == (ok->str[j] == '1'), "valve map", i);
    }
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: run_vectors FILE.json\n");
        return 2;
    }
    FILE *fh = fopen(argv[1], "rb");
    if (!fh) {
        perror(argv[1]);
        return 2;
    }
    fseek(fh, 0, SEEK_END);
    long size = ftell(fh);
    rewind(fh);
    char *text = malloc((size_t)size + 1);
    if (fread(text, 1, (size_t)size, fh) != (size_t)size) return 2;
    text[size] = 0;
    fclose(fh);
    jnode *root = json_parse(text);
    if (!root) {
        fprintf(stderr, "cannot parse %s\n", argv[1]);
        return 2;
    }
    if ((int)json_num(root, "protocol_version") != PJ_PROTOCOL_VERSION) {
        fprintf(stderr, "vectors are for protocol %g, firmware speaks %u\n", json_num(root, "protocol_version"),
                PJ_PROTOCOL_VERSION);
        return 1;
    }
    crc_vectors(root);
    cobs_vectors(root);
    frame_vectors(root);
    bad_frame_vectors(root);
    config_vectors(root);
    smc_vectors(root);
    pwm_vectors(root);
    printf("%d checks, %d failures\n", checks, failures);
    free(text);
    return failures ? 1 : 0;
}
