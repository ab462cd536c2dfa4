#include "json_min.h"

#include <stdlib.h>
#include <string.h>

#ifndef JSON_POOL
#define JSON_POOL 200000 /* nodes; the QEMU build of the tests uses fewer (RAM) */
#endif
#define POOL JSON_POOL
static jnode pool[POOL];
static size_t used;
static const char *p;

static void ws(void) { while (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t') p++; }

static jnode *value(void);

static jnode *node(int type) {
    if (used >= POOL) return NULL;
    jnode *n = &pool[used++];
    memset(n, 0, sizeof *n);
    n->type = type;
    return n;
}

static int string(const char **s, size_t *len) {
    if (*p != '"') return 0;
    *s = ++p;
    while (*p && *p != '"') p += (*p == '\\') ? 2 : 1;
    if (*p != '"') return 0;
    *len = (size_t)(p - *s);
    p++;
    return 1;
}

static jnode *members(int type) {
    jnode *n = node(type), *last = NULL;
    if (!n) return NULL;
    p++;
    ws();
    char close = type == J_OBJ ? '}' : ']';
    if (*p == close) { p++; return n; }
    for (;;) {
        const char *key = NULL;
        size_t key_len = 0;
        ws();
        if (type == J_OBJ) {
            if (!string(&key, &key_len)) return NULL;
            ws();
            if (*p++ != ':') return NULL;
        }
        jnode *c = value();
        if (!c) return NULL;
        c->key = key;
        c->key_len = key_len;
        if (last) last->next = c; else n->child = c;
        last = c;
        ws();
        if (*p == ',') { p++; continue; }
        if (*p == close) { p++; return n; }
        return NULL;
    }
}

static jnode *value(void) {
    ws();
    if (*p == '{') return members(J_OBJ);
    if (*p == '[') return members(J_ARR);
    if (*p == '"') {
        jnode *n = node(J_STR);
        if (!n || !string(&n->str, &n->len)) return NULL;
        return n;
    }
    if (!strncmp(p, "true", 4)) { p += 4; jnode *n = node(J_BOOL); if (n) n->num = 1; return n; }
    if (!strncmp(p, "false", 5)) { p += 5; return node(J_BOOL); }
    if (!strncmp(p, "null", 4)) { p += 4; return node(J_NULL); }
    char *end;
    double v = strtod(p, &end);
    if (end == p) return NULL;
    p = end;
    jnode *n = node(J_NUM);
    if (n) n->num = v;
    return n;
}

jnode *json_parse(const char *text) {
    used = 0;
    p = text;
    jnode *n = value();
    ws();
    return (n && *p == 0) ? n : NULL;
}

jnode *json_get(const jnode *obj, const char *key) {
    size_t len = strlen(key);
    for (jnode *c = obj ? obj->child : NULL; c; c = c->next)
        if (c->key_len == len && !strncmp(c->key, key, len)) return c;
    return NULL;
}

double json_num(const jnode *obj, const char *key) {
    jnode *n = json_get(obj, key);
    return n ? n->num : 0.0 / 0.0;
}

int json_hex(const jnode *obj, const char *key, unsigned char *out, size_t cap) {
    return json_hex_str(json_get(obj, key), out, cap);
}

int json_hex_str(const jnode *n, unsigned char *out, size_t cap) {
    if (!n || n->type != J_STR || n->len % 2 || n->len / 2 > cap) return -1;
    for (size_t i = 0; i < n->len / 2; i++) {
        char b[3] = {n->str[2 * i], n->str[2 * i + 1], 0};
        out[i] = (unsigned char)strtoul(b, NULL, 16);
    }
    return (int)(n->len / 2);
}
