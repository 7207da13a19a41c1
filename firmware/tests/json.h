/* A small JSON reader for the host tests (the shared vector file); test code only. */
#ifndef TEST_JSON_H
#define TEST_JSON_H

#include <stddef.h>

typedef enum { J_NULL, J_BOOL, J_NUMBER, J_STRING, J_ARRAY, J_OBJECT } json_kind;

typedef struct json {
    json_kind kind;
    double number;
    char *string;         /* J_STRING */
    size_t count;         /* J_ARRAY / J_OBJECT members */
    char **keys;          /* J_OBJECT */
    struct json **items;
} json;

/* Parse a whole document; NULL on a syntax error. */
json *json_parse(const char *text);
json *json_load(const char *path);
void json_free(json *j);
/* Member of an object by key, or NULL. */
const json *json_get(const json *object, const char *key);
/* Hex string to bytes: returns the byte count, or -1. */
long json_hex(const char *hex, unsigned char *out, size_t room);

#endif
