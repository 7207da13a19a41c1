/* See json.h. Recursive descent over RFC 8259 text (no \u escapes beyond ASCII needed here). */
#include "json.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *skip(const char *p)
{
    while (*p && isspace((unsigned char)*p))
        p++;
    return p;
}

static json *node(json_kind kind)
{
    json *j = calloc(1, sizeof *j);
    if (j)
        j->kind = kind;
    return j;
}

static const char *parse_value(const char *p, json **out);

static const char *parse_string(const char *p, char **out)
{
    size_t cap = 16, n = 0;
    char *s = malloc(cap);
    if (!s || *p != '"')
        return free(s), NULL;
    p++;
    while (*p && *p != '"') {
        char c = *p++;
        if (c == '\\') {
            c = *p++;
            c = c == 'n' ? '\n' : c == 't' ? '\t' : c;
        }
        if (n + 2 > cap) {
            char *t = realloc(s, cap *= 2);
            if (!t)
                return free(s), NULL;
            s = t;
        }
        s[n++] = c;
    }
    if (*p != '"')
        return free(s), NULL;
    s[n] = '\0';
    *out = s;
    return p + 1;
}

static int push(json *j, char *key, json *item)
{
    json **items = realloc(j->items, (j->count + 1) * sizeof *items);
    if (!items)
        return -1;
    j->items = items;
    if (j->kind == J_OBJECT) {
        char **keys = realloc(j->keys, (j->count + 1) * sizeof *keys);
        if (!keys)
            return -1;
        j->keys = keys;
        keys[j->count] = key;
    }
    items[j->count++] = item;
    return 0;
}

static const char *parse_container(const char *p, json **out, int object)
{
    json *j = node(object ? J_OBJECT : J_ARRAY);
    char close = object ? '}' : ']';
    *out = j;
    p = skip(p + 1);
    if (*p == close)
        return p + 1;
    for (;;) {
        char *key = NULL;
        json *item = NULL;
        if (object) {
            p = parse_string(skip(p), &key);
            if (!p || *(p = skip(p)) != ':')
                return free(key), NULL;
            p++;
        }
        p = parse_value(skip(p), &item);
        if (!p || push(j, key, item))
            return free(key), json_free(item), NULL;
        p = skip(p);
        if (*p == ',') {
            p++;
            continue;
        }
        return *p == close ? p + 1 : NULL;
    }
}

static const char *parse_value(const char *p, json **out)
{
    char *end;
    *out = NULL;
    p = skip(p);
    if (*p == '{' || *p == '[')
        return parse_container(p, out, *p == '{');
    if (*p == '"') {
        *out = node(J_STRING);
        return parse_string(p, &(*out)->string);
    }
    if (!strncmp(p, "true", 4) || !strncmp(p, "false", 5)) {
        *out = node(J_BOOL);
        (*out)->number = *p == 't';
        return p + (*p == 't' ? 4 : 5);
    }
    if (!strncmp(p, "null", 4)) {
        *out = node(J_NULL);
        return p + 4;
    }
    *out = node(J_NUMBER);
    (*out)->number = strtod(p, &end);
    return end == p ? NULL : end;
}

json *json_parse(const char *text)
{
    json *j = NULL;
    const char *p = parse_value(text, &j);
    if (!p || *skip(p)) {
        json_free(j);
        return NULL;
    }
    return j;
}

json *json_load(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *text;
    long size;
    json *j;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    text = malloc((size_t)size + 1);
    if (!text || fread(text, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(text);
        return NULL;
    }
    fclose(f);
    text[size] = '\0';
    j = json_parse(text);
    free(text);
    return j;
}

void json_free(json *j)
{
    size_t i;
    if (!j)
        return;
    for (i = 0; i < j->count; i++) {
        json_free(j->items[i]);
        if (j->keys)
            free(j->keys[i]);
    }
    free(j->items);
    free(j->keys);
    free(j->string);
    free(j);
}

const json *json_get(const json *object, const char *key)
{
    size_t i;
    if (!object || object->kind != J_OBJECT)
        return NULL;
    for (i = 0; i < object->count; i++)
        if (strcmp(object->keys[i], key) == 0)
            return object->items[i];
    return NULL;
}

long json_hex(const char *hex, unsigned char *out, size_t room)
{
    size_t n = strlen(hex), i;
    if (n % 2 || n / 2 > room)
        return -1;
    for (i = 0; i < n / 2; i++) {
        unsigned v;
        if (sscanf(hex + 2 * i, "%2x", &v) != 1)
            return -1;
        out[i] = (unsigned char)v;
    }
    return (long)(n / 2);
}
