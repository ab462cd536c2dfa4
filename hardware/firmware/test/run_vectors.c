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
        size_t k = pj_cobs_encode(raw, (size_t)n, out);
        check(k == (size_t)m && !memcmp(out, enc, k), "cobs encode", i);
        int d = pj_cobs_decode(enc, (size_t)m, back, sizeof back);
        check(d == n && !memcmp(back, raw, (size_t)n), "cobs decode", i);
    }
}

static void frame_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "frames")->child; v; v = v->next, i++) {
        unsigned char payload[PJ_MAX_PAYLOAD], wire[PJ_MAX_ENCODED + 1], out[PJ_MAX_ENCODED + 1];
        int n = json_hex(v, "payload", payload, sizeof payload);
        int w = json_hex(v, "wire", wire, sizeof wire);
        uint8_t type = (uint8_t)json_num(v, "type_code");
        size_t k = pj_encode_frame(type, (uint16_t)json_num(v, "seq"), (uint32_t)json_num(v, "t_us"),
                                   payload, (size_t)n, out);
        check(k == (size_t)w && !memcmp(out, wire, k), "frame encode", i);
        pj_frame f;
        int st = pj_decode_frame(wire, (size_t)w - 1, &f);
        check(st == PJ_OK && f.type == type && f.seq == (uint16_t)json_num(v, "seq") &&
                  f.t_us == (uint32_t)json_num(v, "t_us") && f.payload_len == (size_t)n &&
                  !memcmp(f.payload, payload, (size_t)n),
              "frame decode", i);
        jnode *fields = json_get(v, "fields");
        unsigned char packed[PJ_MAX_PAYLOAD];
        size_t plen = 0;
        if (type == PJ_SAMPLE) {
            pj_sample s = {(uint32_t)json_num(fields, "index"), (float)json_num(fields, "angle"),
                           (float)json_num(fields, "velocity"), (float)json_num(fields, "pressure"),
                           (uint16_t)json_num(fields, "pwm"), (uint8_t)json_num(fields, "flags")};
            plen = pj_pack_sample(&s, packed);
        } else if (type == PJ_CONFIG) {
            pj_config c, back;
            double *d = &c.F0;
            static const char *names[PJ_CONFIG_FLOATS] = {
                "F0", "F1", "K0", "K1", "B0", "B1", "m", "r", "FL", "M", "L", "g0", "C1", "C2",
                "C3", "k", "xd", "u_max", "angle_min", "angle_max", "vel_max", "g_min"};
            for (int j = 0; j < PJ_CONFIG_FLOATS; j++) d[j] = json_num(fields, names[j]);
            c.n_samples = (uint32_t)json_num(fields, "n_samples");
            c.mode = (uint8_t)json_num(fields, "mode");
            plen = pj_pack_config(&c, packed);
            check(pj_unpack_config(payload, (size_t)n, &back) == PJ_OK && !memcmp(&back.F0, &c.F0, 8 * PJ_CONFIG_FLOATS),
                  "config unpack", i);
        } else if (type == PJ_INFO) {
            pj_info m = {(uint8_t)json_num(fields, "protocol_version"), (uint8_t)json_num(fields, "fw_major"),
                         (uint8_t)json_num(fields, "fw_minor"), (uint8_t)json_num(fields, "fw_patch"),
                         (uint32_t)json_num(fields, "period_us"), (float)json_num(fields, "u_max"),
                         (float)json_num(fields, "angle_min"), (float)json_num(fields, "angle_max"),
                         (float)json_num(fields, "vel_max"), (float)json_num(fields, "pwm_at_zero"),
                         (uint16_t)json_num(fields, "pwm_max"), (uint8_t)json_num(fields, "capabilities")};
            plen = pj_pack_info(&m, packed);
        } else if (type == PJ_FAULT) {
            plen = pj_pack_fault((uint8_t)json_num(fields, "reason"), (float)json_num(fields, "value"), packed);
        } else if (type == PJ_ACK) {
            plen = pj_pack_ack((uint8_t)json_num(fields, "acked_type"), (uint16_t)json_num(fields, "acked_seq"),
                               (uint8_t)json_num(fields, "status"), packed);
        } else if (type == PJ_HEARTBEAT && n > 0) {
            plen = pj_pack_heartbeat((uint8_t)json_num(fields, "state"), (uint8_t)json_num(fields, "fault"),
                                     (float)json_num(fields, "angle"), (float)json_num(fields, "velocity"), packed);
        } else {
            memcpy(packed, payload, (size_t)n); /* no packer on the rig side (host -> rig only) */
            plen = (size_t)n;
            if (type == PJ_PRESSURE) {
                uint32_t idx;
                float u;
                check(pj_unpack_pressure(payload, (size_t)n, &idx, &u) == PJ_OK &&
                          idx == (uint32_t)json_num(fields, "index") && u == (float)json_num(fields, "pressure"),
                      "pressure unpack", i);
            }
        }
        check(plen == (size_t)n && !memcmp(packed, payload, plen), "payload pack", i);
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

static void pwm_vectors(jnode *root) {
    int i = 0;
    for (jnode *v = json_get(root, "pwm")->child; v; v = v->next, i++)
        check(pj_pressure_to_pwm(json_num(v, "pressure"), PJ_PWM_MAX) == (uint16_t)json_num(v, "pwm"), "pwm", i);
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
    smc_vectors(root);
    pwm_vectors(root);
    printf("%d checks, %d failures\n", checks, failures);
    free(text);
    return failures ? 1 : 0;
}
