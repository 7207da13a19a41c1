/* C twin of the signal source; mirrors pendubot_fmu/signals.py (value_at, breakpoints_of, parse_table,
 * checked_table). */
#include "signal.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pb_design.h"
#include "pendubot_model.h"

/* signals.value_at: the value of the last breakpoint at or before tick, 0 before the first. */
static double value_at(const signal_state *s, long long tick)
{
    int lo = 0, hi = s->count;
    while (lo < hi) {                       /* bisect_right on the ticks */
        int mid = (lo + hi) / 2;
        if (tick < s->ticks[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo ? s->values[lo - 1] : 0.0;
}

/* signals._ticks: a multiple of 5 ms (any sign; the declarations bound start and duration). */
static int ticks(double seconds, const char *field, long long *n, char *msg, size_t msg_len)
{
    char text[32];
    double r = pb_round(seconds / PB_BASE_STEP);
    if (!(fabs(r * PB_BASE_STEP - seconds) <= 1e-9) || fabs(r) > 9.0e15) {
        snprintf(msg, msg_len, "%s: must be a multiple of 5 ms (got %s s)", field, pb_repr(seconds, text, 32));
        return -1;
    }
    *n = (long long)r;
    return 0;
}

/* One number as Python's float() reads it: optional sign, digits with single underscores between
 * them, an optional fraction and exponent, or inf / infinity / nan in any case. */
static int read_float(const char *token, size_t len, double *value)
{
    char clean[128];
    size_t i = 0, k = 0;
    int digits = 0;
    if (len == 0 || len >= sizeof clean)
        return -1;
    if (token[i] == '+' || token[i] == '-')
        clean[k++] = token[i++];
    {
        const char *words[3] = {"infinity", "inf", "nan"};
        int w;
        for (w = 0; w < 3; w++) {
            size_t wl = strlen(words[w]), j;
            if (len - i != wl)
                continue;
            for (j = 0; j < wl && tolower((unsigned char)token[i + j]) == words[w][j]; j++)
                ;
            if (j == wl) {
                *value = w == 2 ? NAN : (token[0] == '-' ? -INFINITY : INFINITY);
                return 0;
            }
        }
    }
    for (; i < len; i++) {
        char ch = token[i];
        if (ch == '_') {
            if (i == 0 || i + 1 >= len || !isdigit((unsigned char)token[i - 1]) || !isdigit((unsigned char)token[i + 1]))
                return -1;
            continue;
        }
        if (isdigit((unsigned char)ch)) {
            digits = 1;
        } else if (ch == 'e' || ch == 'E') {
            if (!digits)
                return -1;
            clean[k++] = ch;
            if (i + 1 < len && (token[i + 1] == '+' || token[i + 1] == '-'))
                clean[k++] = token[++i];
            if (i + 1 >= len || !isdigit((unsigned char)token[i + 1]))
                return -1;
            continue;
        } else if (ch != '.') {
            return -1;
        }
        clean[k++] = ch;
    }
    clean[k] = '\0';
    if (!digits)
        return -1;
    {
        char *end;
        *value = strtod(clean, &end);
        return *end == '\0' ? 0 : -1;
    }
}

/* signals.parse_table and checked_table into the state's breakpoints. */
static int parse_table(const char *text, signal_state *s, char *msg, size_t msg_len)
{
    const char *item = text;
    char t1[32], t2[32];
    int entry = 0;
    s->count = 0;
    while (1) {
        const char *end = strchr(item, ';');
        size_t item_len = end ? (size_t)(end - item) : strlen(item);
        const char *tok[3];
        size_t tok_len[3];
        int n_tok = 0;
        size_t i = 0;
        while (i < item_len) {                  /* item.split() */
            while (i < item_len && isspace((unsigned char)item[i]))
                i++;
            if (i >= item_len)
                break;
            if (n_tok < 3) {
                tok[n_tok] = item + i;
                tok_len[n_tok] = 0;
            }
            while (i < item_len && !isspace((unsigned char)item[i])) {
                if (n_tok < 3)
                    tok_len[n_tok]++;
                i++;
            }
            n_tok++;
        }
        if (n_tok > 0) {                        /* an item that is not blank */
            double t, v, n;
            if (n_tok != 2 || read_float(tok[0], tok_len[0], &t) || read_float(tok[1], tok_len[1], &v)) {
                int shown = (int)item_len;
                while (shown > 0 && isspace((unsigned char)item[shown - 1]))
                    shown--;
                while (shown > 0 && isspace((unsigned char)*item)) {
                    item++;
                    shown--;
                }
                snprintf(msg, msg_len, "table: entry %d: expected 'time value', got '%.*s'", entry, shown, item);
                return -1;
            }
            n = isfinite(t) ? pb_round(t / PB_BASE_STEP) : 0.0;
            if (!isfinite(t) || n < 0.0 || fabs(n * PB_BASE_STEP - t) > 1e-9 || n > 9.0e15) {
                snprintf(msg, msg_len, "table: entry %d: time must be a non-negative multiple of 5 ms (got %s s)",
                         entry, pb_repr(t, t1, 32));
                return -1;
            }
            if (!isfinite(v)) {
                snprintf(msg, msg_len, "table: entry %d: value must be finite (got %s)", entry, pb_repr(v, t1, 32));
                return -1;
            }
            if (s->count > 0 && (long long)n <= s->ticks[s->count - 1]) {
                snprintf(msg, msg_len, "table: entry %d: times must increase (got %s s after %s s)", entry,
                         pb_repr(t, t1, 32), pb_repr((double)s->ticks[s->count - 1] * PB_BASE_STEP, t2, 32));
                return -1;
            }
            if (s->count == SIGNAL_MAX_POINTS) {
                snprintf(msg, msg_len, "table: more than %d entries (the C twin's limit)", SIGNAL_MAX_POINTS);
                return -1;
            }
            s->ticks[s->count] = (long long)n;
            s->values[s->count] = v;
            s->count++;
            entry++;
        }
        if (!end)
            break;
        item = end + 1;
    }
    return 0;
}

int signal_setup(const signal_params *p, signal_state *s, double *y, char *msg, size_t msg_len)
{
    long long start, duration;
    if (pb_ticks_of(p->period, "period", 0, &s->n_ticks, msg, msg_len))
        return -1;
    if (memchr(p->table, '\0', SIGNAL_TABLE_CHARS) == NULL) {
        snprintf(msg, msg_len, "table: longer than %d characters (the C twin's limit)", SIGNAL_TABLE_CHARS - 1);
        return -1;
    }
    if (ticks(p->start, "start", &start, msg, msg_len) || ticks(p->duration, "duration", &duration, msg, msg_len))
        return -1;
    if (p->kind == SIGNAL_KIND_PULSE && duration == 0) {
        snprintf(msg, msg_len, "duration: a pulse needs a duration > 0");
        return -1;
    }
    if (p->kind == SIGNAL_KIND_TABLE) {
        if (parse_table(p->table, s, msg, msg_len))
            return -1;
    } else if (p->kind == SIGNAL_KIND_PULSE) {
        s->ticks[0] = start;
        s->values[0] = p->value;
        s->ticks[1] = start + duration;
        s->values[1] = 0.0;
        s->count = 2;
    } else {
        s->ticks[0] = start;
        s->values[0] = p->value;
        s->count = 1;
    }
    y[0] = value_at(s, 0);
    return 0;
}

void signal_step(const signal_params *p, signal_state *s, long long tick, const double *u, double *y)
{
    (void)p;
    (void)u;
    y[0] = value_at(s, tick + s->n_ticks);
}
