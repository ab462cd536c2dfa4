/* A minimal JSON reader for the test vectors (objects, arrays, numbers, strings, true/false/null).
 * Test-only: fixed node pool, no escapes beyond \" and \\. */
#ifndef JSON_MIN_H
#define JSON_MIN_H

#include <stddef.h>

enum { J_NULL, J_BOOL, J_NUM, J_STR, J_ARR, J_OBJ };

typedef struct jnode {
    int type;
    double num;
    const char *str; /* not terminated: str[0 .. len) */
    size_t len;
    const char *key; /* member name when inside an object */
    size_t key_len;
    struct jnode *child, *next;
} jnode;

jnode *json_parse(const char *text); /* NULL on a syntax error */
jnode *json_get(const jnode *obj, const char *key);
double json_num(const jnode *obj, const char *key);
/* Hex string member decoded into out; returns its byte length or -1. */
int json_hex(const jnode *obj, const char *key, unsigned char *out, size_t cap);
/* The same for a string node itself (an array element). */
int json_hex_str(const jnode *n, unsigned char *out, size_t cap);

#endif
