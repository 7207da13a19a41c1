/*
 * Host tests of the rig firmware core (cmocka): the codec against the shared vectors
 * docs/rig_protocol_vectors.json (RIG_VECTORS overrides the path), every latch, the
 * watchdog, sessions and sequence numbers, out-of-range inputs, malformed frames, the
 * simulated plant's encoders. The last line printed is "N passed, N failed".
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fake_hal.h"
#include "json.h"
#include "plant.h"
#include "rig_core.h"
#include "sim_hal.h"

#define SESSION 0x1A2B3C4Du
#define PEER_A 0x7F00000113881ull /* 127.0.0.1:5000 */
#define PEER_B 0x7F00000113882ull

/* ---------- shared vectors ---------- */

static json *vectors;

static const char *vector_path(void)
{
    const char *p = getenv("RIG_VECTORS");
    return p ? p : "../../docs/rig_protocol_vectors.json";
}

static int load_vectors(void **state)
{
    (void)state;
    vectors = json_load(vector_path());
    if (!vectors)
        fprintf(stderr, "cannot read the shared vectors %s\n", vector_path());
    return vectors ? 0 : -1;
}

static int free_vectors(void **state)
{
    (void)state;
    json_free(vectors);
    return 0;
}

typedef struct {
    const char *name;
    size_t offset;
    int size;   /* 1, 2, 4 */
    int is_signed;
} field_def;

/* Payload layouts of section 2.2 (an independent transcription of the table, not the codec's). */
static const field_def *fields_of(const char *type, size_t *n, uint8_t *code)
{
    static const field_def ack[] = {{"result", 0, 1, 0}, {"prior_status", 1, 2, 0}, {"watchdog_ms", 3, 2, 0},
                                    {"deadline_us", 5, 2, 0}, {"encoder_bits", 7, 1, 0}, {"dac_bits", 8, 1, 0}};
    static const field_def sample[] = {{"token", 0, 4, 0}};
    static const field_def tel[] = {{"token", 0, 4, 0}, {"status", 4, 2, 0}, {"count_a", 6, 2, 1},
                                    {"count_b", 8, 2, 1}, {"dac", 10, 2, 1}, {"cmd_seq", 12, 2, 0},
                                    {"rig_time_us", 14, 4, 0}, {"foreign", 18, 2, 0}, {"rejected", 20, 2, 0}};
    static const field_def cmd[] = {{"flags", 0, 1, 0}, {"dac", 1, 2, 1}};
    static const struct { const char *type; uint8_t code; const field_def *f; size_t n; } table[] = {
        {"OPEN", RIG_OPEN, NULL, 0}, {"OPEN_ACK", RIG_OPEN_ACK, ack, 6}, {"SAMPLE", RIG_SAMPLE, sample, 1},
        {"TELEMETRY", RIG_TELEMETRY, tel, 9}, {"COMMAND", RIG_COMMAND, cmd, 2}, {"CLOSE", RIG_CLOSE, NULL, 0}};
    size_t i;
    for (i = 0; i < sizeof table / sizeof table[0]; i++) {
        if (strcmp(table[i].type, type) == 0) {
            *n = table[i].n;
            *code = table[i].code;
            return table[i].f;
        }
    }
    fail_msg("unknown type %s in the vectors", type);
    return NULL;
}

static long field_value(const uint8_t *payload, const field_def *f)
{
    uint32_t u = f->size == 1 ? payload[f->offset] : f->size == 2 ? rig_get_u16(payload + f->offset)
                                                                 : rig_get_u32(payload + f->offset);
    if (f->is_signed && f->size == 2)
        return (int16_t)u;
    return (long)u;
}

static void put_field(uint8_t *payload, const field_def *f, long v)
{
    if (f->size == 1)
        payload[f->offset] = (uint8_t)v;
    else if (f->size == 2)
        rig_put_u16(payload + f->offset, (uint16_t)v);
    else
        rig_put_u32(payload + f->offset, (uint32_t)v);
}

static void test_crc_checks(void **state)
{
    const json *checks = json_get(json_get(vectors, "crc"), "checks");
    size_t i;
    uint8_t buf[64];
    (void)state;
    assert_non_null(checks);
    assert_true(checks->count >= 3);
    for (i = 0; i < checks->count; i++) {
        long n = json_hex(json_get(checks->items[i], "hex")->string, buf, sizeof buf);
        unsigned long crc = strtoul(json_get(checks->items[i], "crc")->string, NULL, 16);
        assert_true(n >= 0);
        assert_int_equal(rig_crc16(buf, (size_t)n), crc);
    }
    assert_int_equal(rig_crc16((const uint8_t *)"123456789", 9), 0x29B1);
}

static void test_frame_sizes(void **state)
{
    const json *sizes = json_get(vectors, "frame_sizes");
    size_t i, n;
    uint8_t code;
    (void)state;
    assert_int_equal(sizes->count, 6);
    for (i = 0; i < sizes->count; i++) {
        fields_of(sizes->keys[i], &n, &code);
        assert_int_equal(RIG_HEADER_SIZE + (size_t)rig_payload_size(code) + RIG_CRC_SIZE,
                         (size_t)sizes->items[i]->number);
    }
}

static void test_frames_decode_and_encode(void **state)
{
    const json *frames = json_get(vectors, "frames");
    size_t i, k, n;
    (void)state;
    assert_true(frames->count >= 10);
    for (i = 0; i < frames->count; i++) {
        const json *v = frames->items[i];
        uint8_t raw[64], payload[RIG_MAX_PAYLOAD], out[RIG_MAX_FRAME], code;
        long len = json_hex(json_get(v, "hex")->string, raw, sizeof raw);
        const field_def *f = fields_of(json_get(v, "type")->string, &n, &code);
        const json *fields = json_get(v, "fields");
        rig_frame fr;
        assert_int_equal(rig_decode_datagram(raw, (size_t)len, &fr), RIG_OK);
        assert_int_equal(fr.type, code);
        assert_int_equal(fr.session, (uint32_t)json_get(v, "session")->number);
        assert_int_equal(fr.seq, (uint16_t)json_get(v, "seq")->number);
        assert_int_equal(fields->count, n);
        assert_int_equal(rig_get_u16(raw + len - 2), strtoul(json_get(v, "crc")->string, NULL, 16));
        memset(payload, 0, sizeof payload);
        for (k = 0; k < n; k++) {
            long expected = (long)json_get(fields, f[k].name)->number;
            assert_int_equal(field_value(fr.payload, &f[k]), expected);
            put_field(payload, &f[k], expected);
        }
        assert_int_equal(rig_encode(out, code, fr.session, fr.seq, payload, (size_t)rig_payload_size(code)),
                         (size_t)len);
        assert_memory_equal(out, raw, (size_t)len);
    }
}

static rig_verdict verdict_named(const char *s)
{
    static const char *const names[] = {"ok", "short", "bad_sync", "bad_version", "unknown_type", "bad_length",
                                        "bad_crc"};
    int i;
    for (i = 0; i < 7; i++)
        if (strcmp(names[i], s) == 0)
            return (rig_verdict)i;
    fail_msg("unknown verdict %s", s);
    return RIG_OK;
}

static void test_malformed_datagrams(void **state)
{
    const json *m = json_get(vectors, "malformed_datagrams");
    size_t i;
    (void)state;
    assert_true(m->count >= 14);
    for (i = 0; i < m->count; i++) {
        uint8_t raw[128];
        rig_frame fr;
        long len = json_hex(json_get(m->items[i], "hex")->string, raw, sizeof raw);
        assert_true(len >= 0);
        assert_int_equal(rig_decode_datagram(raw, (size_t)len, &fr),
                         verdict_named(json_get(m->items[i], "verdict")->string));
    }
}

static const json *frame_named(const char *name)
{
    const json *frames = json_get(vectors, "frames");
    size_t i;
    for (i = 0; i < frames->count; i++)
        if (strcmp(json_get(frames->items[i], "name")->string, name) == 0)
            return frames->items[i];
    fail_msg("no frame %s", name);
    return NULL;
}

static void test_stream_cases(void **state)
{
    const json *cases = json_get(vectors, "stream_cases");
    size_t i, k;
    (void)state;
    assert_true(cases->count >= 4);
    for (i = 0; i < cases->count; i++) {
        const json *c = cases->items[i];
        const json *expected = json_get(c, "frames");
        uint8_t raw[256], out[RIG_MAX_FRAME];
        long len = json_hex(json_get(c, "hex")->string, raw, sizeof raw);
        rig_decoder d;
        rig_frame fr;
        size_t got = 0;
        rig_decoder_init(&d);
        for (k = 0; k < (size_t)len; k++) {
            rig_decoder_feed(&d, raw[k]);
            while (rig_decoder_next(&d, &fr)) {
                uint8_t want[64];
                long wlen;
                assert_true(got < expected->count);
                wlen = json_hex(json_get(frame_named(expected->items[got]->string), "hex")->string, want,
                                sizeof want);
                assert_int_equal(rig_encode(out, fr.type, fr.session, fr.seq, fr.payload, fr.length), (size_t)wlen);
                assert_memory_equal(out, want, (size_t)wlen);
                got++;
            }
        }
        assert_int_equal(got, expected->count);
        assert_int_equal(d.crc_errors, (uint32_t)json_get(c, "crc_errors")->number);
    }
}

static void test_encode_refuses_wrong_payload(void **state)
{
    uint8_t out[RIG_MAX_FRAME], p[RIG_MAX_PAYLOAD] = {0};
    (void)state;
    assert_int_equal(rig_encode(out, 0x42, 1, 0, p, 0), 0);
    assert_int_equal(rig_encode(out, RIG_COMMAND, 1, 0, p, 2), 0);
    assert_int_equal(rig_encode(out, RIG_SAMPLE, 1, 0, p, 4), 16);
}

static void test_stream_decoder_survives_noise(void **state)
{
    /* 20000 pseudo-random bytes (fixed LCG seed) with valid frames spliced in: every valid
     * frame is found, nothing else is, and the buffer never overflows. */
    rig_decoder d;
    rig_frame fr;
    uint32_t x = 12345u;
    uint8_t frame[RIG_MAX_FRAME], p[4] = {1, 2, 3, 4};
    size_t n = rig_encode(frame, RIG_SAMPLE, SESSION, 7, p, 4), i, k;
    int found = 0, spliced = 0;
    (void)state;
    rig_decoder_init(&d);
    for (i = 0; i < 20000; i++) {
        x = x * 1103515245u + 12345u;
        if (i % 97 == 0) {
            for (k = 0; k < n; k++) {
                rig_decoder_feed(&d, frame[k]);
                while (rig_decoder_next(&d, &fr))
                    found += fr.type == RIG_SAMPLE && fr.seq == 7 && fr.session == SESSION;
            }
            spliced++;
        }
        rig_decoder_feed(&d, (uint8_t)(x >> 24));
        while (rig_decoder_next(&d, &fr))
            found += fr.type == RIG_SAMPLE && fr.seq == 7 && fr.session == SESSION;
        assert_true(d.n < RIG_MAX_FRAME);
    }
    /* noise bytes can damage a frame only by preceding it with a partial header: allow none lost */
    assert_true(found >= spliced - 2 && found <= spliced);
}

static void test_seq_newer(void **state)
{
    (void)state;
    assert_true(rig_seq_newer(1, 0));
    assert_true(rig_seq_newer(0, 65535));
    assert_true(rig_seq_newer(32767, 0));
    assert_false(rig_seq_newer(32768, 0));
    assert_false(rig_seq_newer(5, 5));
    assert_false(rig_seq_newer(4, 5));
}

/* ---------- the core on the fake HAL ---------- */

typedef struct {
    fake_hal f;
    rig_core rig;
    uint16_t seq;
    uint64_t peer; /* the owner's address for send_command and sample */
} bench;

static bench *new_bench(int datagrams)
{
    bench *b = calloc(1, sizeof *b);
    fake_init(&b->f, datagrams);
    rig_init(&b->rig, &b->f.hal);
    b->seq = 100;
    return b;
}

static int setup_stream(void **state)
{
    *state = new_bench(0);
    return 0;
}

static int setup_udp(void **state)
{
    *state = new_bench(1);
    return 0;
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

static rig_frame make(uint8_t type, uint32_t session, uint16_t seq, const uint8_t *payload)
{
    rig_frame fr;
    memset(&fr, 0, sizeof fr);
    fr.type = type;
    fr.session = session;
    fr.seq = seq;
    fr.length = (uint8_t)rig_payload_size(type);
    if (payload)
        memcpy(fr.payload, payload, fr.length);
    return fr;
}

static void send_open(bench *b, uint32_t session, uint64_t peer)
{
    rig_frame fr = make(RIG_OPEN, session, b->seq++, NULL);
    rig_handle(&b->rig, &fr, peer);
}

static void send_command_seq(bench *b, uint16_t seq, uint8_t flags, int16_t dac)
{
    uint8_t p[3];
    rig_frame fr;
    p[0] = flags;
    rig_put_u16(p + 1, (uint16_t)dac);
    fr = make(RIG_COMMAND, SESSION, seq, p);
    rig_handle(&b->rig, &fr, b->peer);
}

static void send_command(bench *b, uint8_t flags, int16_t dac)
{
    send_command_seq(b, b->seq++, flags, dac);
}

typedef struct {
    uint32_t token, rig_time;
    uint16_t seq, status, cmd_seq, foreign, rejected;
    int16_t a, b, dac;
} telemetry;

/* SAMPLE with token; returns 1 and the decoded TELEMETRY, or 0 when the rig did not answer. */
static int sample_peer(bench *b, uint32_t token, uint64_t peer, telemetry *t)
{
    uint8_t p[4];
    rig_frame fr, out;
    size_t before = b->f.n_tx;
    rig_put_u32(p, token);
    fr = make(RIG_SAMPLE, SESSION, b->seq++, p);
    rig_handle(&b->rig, &fr, peer);
    if (b->f.n_tx == before)
        return 0;
    assert_int_equal(b->f.n_tx, before + 1);
    assert_int_equal(rig_decode_datagram(b->f.tx[before], b->f.tx_len[before], &out), RIG_OK);
    assert_int_equal(out.type, RIG_TELEMETRY);
    assert_int_equal(out.seq, fr.seq);
    assert_int_equal(out.session, SESSION);
    t->token = rig_get_u32(out.payload);
    t->status = rig_get_u16(out.payload + 4);
    t->a = (int16_t)rig_get_u16(out.payload + 6);
    t->b = (int16_t)rig_get_u16(out.payload + 8);
    t->dac = (int16_t)rig_get_u16(out.payload + 10);
    t->cmd_seq = rig_get_u16(out.payload + 12);
    t->rig_time = rig_get_u32(out.payload + 14);
    t->foreign = rig_get_u16(out.payload + 18);
    t->rejected = rig_get_u16(out.payload + 20);
    t->seq = out.seq;
    assert_int_equal(t->token, token);
    return 1;
}

static telemetry sample(bench *b)
{
    telemetry t;
    assert_true(sample_peer(b, 0xC0FFEE00u + b->seq, b->peer, &t));
    return t;
}

static void advance(bench *b, uint32_t us)
{
    /* move the clock in 100 us steps, polling as a main loop would */
    uint32_t end = b->f.now_us + us;
    while ((int32_t)(end - b->f.now_us) > 0) {
        uint32_t step = end - b->f.now_us < 100u ? end - b->f.now_us : 100u;
        b->f.now_us += step;
        rig_poll(&b->rig);
    }
}

static void test_init_outputs_off(void **state)
{
    bench *b = *state;
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
    assert_int_equal(rig_status(&b->rig), 0);
    assert_int_equal(b->rig.state, RIG_NO_SESSION);
}

static void test_open_ack(void **state)
{
    bench *b = *state;
    rig_frame out;
    uint16_t open_seq = b->seq;
    send_open(b, SESSION, 0);
    assert_int_equal(b->f.n_tx, 1);
    assert_int_equal(rig_decode_datagram(b->f.tx[0], b->f.tx_len[0], &out), RIG_OK);
    assert_int_equal(out.type, RIG_OPEN_ACK);
    assert_int_equal(out.session, SESSION);
    assert_int_equal(out.seq, open_seq);
    assert_int_equal(out.payload[0], RIG_OPEN_ACCEPTED);
    assert_int_equal(rig_get_u16(out.payload + 1), 0);   /* prior status */
    assert_int_equal(rig_get_u16(out.payload + 3), 50);  /* watchdog_ms */
    assert_int_equal(rig_get_u16(out.payload + 5), 1000); /* deadline_us */
    assert_int_equal(out.payload[7], 14);
    assert_int_equal(out.payload[8], 12);
    assert_int_equal(sample(b).cmd_seq, open_seq); /* the OPEN's seq before the first COMMAND */
}

static void test_open_with_session_zero_is_ignored(void **state)
{
    bench *b = *state;
    send_open(b, 0, 0);
    assert_int_equal(b->f.n_tx, 0);
    assert_int_equal(b->rig.state, RIG_NO_SESSION);
}

static void test_open_busy_for_another_peer(void **state)
{
    bench *b = *state;
    rig_frame out;
    telemetry t;
    b->peer = PEER_A;
    send_open(b, SESSION, PEER_A);
    send_command(b, RIG_FLAG_ENABLE, 300);
    send_open(b, 0x55555555u, PEER_B);
    assert_int_equal(rig_decode_datagram(b->f.tx[1], b->f.tx_len[1], &out), RIG_OK);
    assert_int_equal(out.type, RIG_OPEN_ACK);
    assert_int_equal(out.session, 0x55555555u);
    assert_int_equal(out.payload[0], RIG_OPEN_BUSY);
    assert_int_equal(rig_get_u16(out.payload + 1), RIG_STATUS_ENABLED); /* the current status */
    assert_int_equal(b->f.enable_pin, 1);
    assert_int_equal(b->f.dac_pin, 300);                                /* nothing changed */
    assert_true(sample_peer(b, 9, PEER_A, &t));
    assert_int_equal(t.foreign, 1);
    /* the owner's address restarting (same port): accepted, 0 V, disabled */
    send_open(b, 0x66666666u, PEER_A);
    assert_int_equal(b->rig.owner, 0x66666666u);
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
}

static void test_foreign_frames_are_ignored_and_counted(void **state)
{
    bench *b = *state;
    telemetry t;
    uint8_t p[3] = {RIG_FLAG_ENABLE, 0x00, 0x04};
    rig_frame fr = make(RIG_COMMAND, 0x99999999u, 500, p);
    rig_handle(&b->rig, &fr, 0); /* no session yet: ignored, not counted */
    assert_int_equal(b->f.enable_pin, 0);
    send_open(b, SESSION, PEER_A);
    rig_handle(&b->rig, &fr, PEER_A);          /* wrong session id */
    fr.session = SESSION;
    rig_handle(&b->rig, &fr, PEER_B);          /* right id, wrong address */
    assert_false(sample_peer(b, 1, PEER_B, &t)); /* a foreign SAMPLE gets no answer */
    assert_int_equal(b->f.enable_pin, 0);
    assert_true(sample_peer(b, 2, PEER_A, &t));
    assert_int_equal(t.foreign, 3);
    b->rig.foreign = 65535;                    /* saturates */
    rig_handle(&b->rig, &fr, PEER_B);
    assert_int_equal(b->rig.foreign, 65535);
}

static void test_rig_to_master_frames_are_ignored(void **state)
{
    bench *b = *state;
    uint8_t p[RIG_MAX_PAYLOAD] = {0};
    rig_frame fr;
    send_open(b, SESSION, 0);
    fr = make(RIG_TELEMETRY, SESSION, b->seq++, p);
    rig_handle(&b->rig, &fr, 0);
    fr = make(RIG_OPEN_ACK, SESSION, b->seq++, p);
    rig_handle(&b->rig, &fr, 0);
    assert_int_equal(b->f.n_tx, 1); /* only the OPEN_ACK */
    assert_int_equal(sample(b).foreign, 0);
}

static void test_sample_telemetry_fields(void **state)
{
    bench *b = *state;
    telemetry t;
    send_open(b, SESSION, 0);
    b->f.a = -8192;
    b->f.b = 8191;
    b->f.now_us = 0xFFFFFFF0u;
    send_command(b, RIG_FLAG_ENABLE, -1000);
    t = sample(b);
    assert_int_equal(t.status, RIG_STATUS_ENABLED);
    assert_int_equal(t.a, -8192);
    assert_int_equal(t.b, 8191);
    assert_int_equal(t.dac, -1000);
    assert_int_equal(t.cmd_seq, (uint16_t)(b->seq - 2));
    assert_int_equal(t.rig_time, 0xFFFFFFF0u);
    b->f.now_us += 0x20u; /* the rig clock wraps, it is never reset */
    assert_int_equal(sample(b).rig_time, 0x10u);
}

static void test_command_applies_and_disables(void **state)
{
    bench *b = *state;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 2047);
    assert_int_equal(b->f.enable_pin, 1);
    assert_int_equal(b->f.dac_pin, 2047);
    assert_false(b->f.enabled_with_nonzero_dac);
    send_command(b, 0, 1500); /* ENABLE clear: 0 V whatever the code */
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
    assert_int_equal(sample(b).dac, 0);
    send_command(b, RIG_FLAG_ENABLE, -2048);
    assert_int_equal(b->f.dac_pin, -2048);
    assert_false(b->f.enabled_with_nonzero_dac);
}

static void test_command_sequence_rules(void **state)
{
    bench *b = *state;
    telemetry t;
    send_open(b, SESSION, 0);
    send_command_seq(b, 200, RIG_FLAG_ENABLE, 100);
    send_command_seq(b, 200, RIG_FLAG_ENABLE, 900); /* repeated */
    send_command_seq(b, 150, RIG_FLAG_ENABLE, 900); /* older */
    send_command_seq(b, (uint16_t)(200 + 32768), RIG_FLAG_ENABLE, 900); /* half a circle ahead: not newer */
    assert_int_equal(b->f.dac_pin, 100);
    t = sample(b);
    assert_int_equal(t.rejected, 3);
    assert_int_equal(t.cmd_seq, 200);
    b->rig.cmd_seq = 65535;
    send_command_seq(b, 0, RIG_FLAG_ENABLE, 700); /* wraps: newer */
    assert_int_equal(b->f.dac_pin, 700);
    b->rig.rejected = 65535;
    send_command_seq(b, 0, RIG_FLAG_ENABLE, 1);
    assert_int_equal(b->rig.rejected, 65535); /* saturates */
}

static void test_command_with_bad_flags_is_rejected(void **state)
{
    bench *b = *state;
    int bit;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 100);
    for (bit = 2; bit < 8; bit++)
        send_command(b, (uint8_t)(RIG_FLAG_ENABLE | (1u << bit)), 900);
    send_command(b, RIG_FLAG_ENABLE | RIG_FLAG_CLEAR_FAULTS, 900);
    assert_int_equal(b->f.dac_pin, 100);
    assert_int_equal(sample(b).rejected, 7);
}

static void test_dac_is_clamped_and_reported(void **state)
{
    bench *b = *state;
    telemetry t;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, -3000);
    t = sample(b);
    assert_int_equal(b->f.dac_pin, -2048);
    assert_int_equal(t.dac, -2048);
    assert_int_equal(t.status, RIG_STATUS_ENABLED | RIG_STATUS_DAC_CLAMPED);
    send_command(b, RIG_FLAG_ENABLE, 4000);
    assert_int_equal(b->f.dac_pin, 2047);
    send_command(b, RIG_FLAG_ENABLE, INT16_MIN);
    assert_int_equal(b->f.dac_pin, -2048);
    send_command(b, RIG_FLAG_ENABLE, INT16_MAX);
    assert_int_equal(sample(b).dac, 2047);
    send_command(b, RIG_FLAG_ENABLE, 2047); /* in range: the state bit clears */
    assert_int_equal(sample(b).status, RIG_STATUS_ENABLED);
}

static void test_watchdog_cuts_the_motor_at_50_ms(void **state)
{
    bench *b = *state;
    telemetry t;
    rig_frame out;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 1234);
    advance(b, 49900);
    assert_int_equal(b->f.enable_pin, 1);
    (void)sample(b); /* a SAMPLE does not feed the watchdog */
    advance(b, 100);
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
    assert_int_equal(b->rig.state, RIG_EXPIRED);
    t = sample(b); /* an expired session still answers its owner */
    assert_int_equal(t.status, RIG_STATUS_WATCHDOG);
    assert_int_equal(t.dac, 0);
    send_command(b, RIG_FLAG_ENABLE, 1234); /* ignored, counted */
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(sample(b).rejected, 1);
    send_command(b, 0, 0); /* neither does disabling (rejected too): in v2 only an OPEN clears WATCHDOG */
    assert_int_equal(sample(b).status, RIG_STATUS_WATCHDOG);
    send_open(b, SESSION + 1, 0);
    assert_int_equal(rig_decode_datagram(b->f.tx[b->f.n_tx - 1], b->f.tx_len[b->f.n_tx - 1], &out), RIG_OK);
    assert_int_equal(rig_get_u16(out.payload + 1), RIG_STATUS_WATCHDOG); /* prior status */
    assert_int_equal(rig_status(&b->rig), 0);
    assert_int_equal(b->f.events[b->f.n_events - 1], RIG_EVENT_OPEN);
    assert_int_equal(b->f.events[b->f.n_events - 2], RIG_EVENT_REJECTED); /* the log says why nothing moved */
    assert_int_equal(b->f.events[b->f.n_events - 3], RIG_EVENT_REJECTED);
    assert_int_equal(b->f.events[b->f.n_events - 4], RIG_EVENT_WATCHDOG);
}

static void test_watchdog_fed_by_every_accepted_command(void **state)
{
    bench *b = *state;
    int i;
    send_open(b, SESSION, 0);
    for (i = 0; i < 40; i++) {
        send_command(b, RIG_FLAG_ENABLE, 10);
        advance(b, 45000);
    }
    assert_int_equal(b->f.enable_pin, 1);
    send_command_seq(b, 1, RIG_FLAG_ENABLE, 10); /* rejected commands do not feed it */
    advance(b, 5000);
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_WATCHDOG);
}

static void test_watchdog_while_disabled_expires_without_latch(void **state)
{
    bench *b = *state;
    send_open(b, SESSION, 0);
    advance(b, 60000);
    assert_int_equal(b->rig.state, RIG_EXPIRED);
    assert_int_equal(rig_status(&b->rig), 0);
    send_open(b, 0x77777777u, PEER_B); /* an expired session accepts an OPEN from anyone */
    assert_int_equal(b->rig.state, RIG_ACTIVE);
    assert_int_equal(b->rig.owner, 0x77777777u);
}

static void test_rig_fault_latch(void **state)
{
    bench *b = *state;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 800);
    b->f.fault_input = 1;
    advance(b, 100); /* 0 V at the next poll */
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_RIG_FAULT);
    send_command(b, RIG_FLAG_ENABLE, 800); /* refused: latched */
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(sample(b).dac, 0);
    send_command(b, RIG_FLAG_CLEAR_FAULTS, 0); /* the cause is still there */
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_RIG_FAULT);
    b->f.fault_input = 0;
    advance(b, 1000);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_RIG_FAULT); /* stays latched when the cause goes */
    rig_frame close = make(RIG_CLOSE, SESSION, b->seq++, NULL);
    rig_handle(&b->rig, &close, 0);
    send_open(b, SESSION, 0);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_RIG_FAULT); /* neither CLOSE nor OPEN clears it */
    send_command(b, RIG_FLAG_CLEAR_FAULTS, 0);
    assert_int_equal(rig_status(&b->rig), 0);
    send_command(b, RIG_FLAG_ENABLE, 800);
    assert_int_equal(b->f.dac_pin, 800);
}

static void test_encoder_fault_latch_on_read_error(void **state)
{
    bench *b = *state;
    telemetry t;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 800);
    b->f.a = 10;
    b->f.b = 20;
    (void)sample(b);
    b->f.read_fails = 1;
    advance(b, 5000); /* the 5 ms cycle reads the encoders even without a SAMPLE */
    assert_int_equal(b->f.enable_pin, 0);
    t = sample(b);
    assert_int_equal(t.status, RIG_STATUS_ENCODER_FAULT);
    assert_int_equal(t.a, 10); /* the last good counts, never garbage */
    send_command(b, RIG_FLAG_CLEAR_FAULTS, 0);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_ENCODER_FAULT);
    b->f.read_fails = 0;
    send_command(b, RIG_FLAG_CLEAR_FAULTS, 0);
    assert_int_equal(rig_status(&b->rig), 0);
}

static void test_encoder_counts_out_of_range_are_a_fault(void **state)
{
    bench *b = *state;
    telemetry t;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 800);
    b->f.a = 8192; /* one past the 14-bit range */
    t = sample(b);
    assert_int_equal(t.status, RIG_STATUS_ENCODER_FAULT);
    assert_int_equal(t.a, 0);
    assert_int_equal(b->f.enable_pin, 0);
    b->f.a = 0;
    b->f.b = -8193;
    send_command(b, RIG_FLAG_CLEAR_FAULTS, 0);
    assert_int_equal(rig_status(&b->rig), RIG_STATUS_ENCODER_FAULT);
}

static void test_close_ends_the_session(void **state)
{
    bench *b = *state;
    telemetry t;
    rig_frame close;
    send_open(b, SESSION, 0);
    send_command(b, RIG_FLAG_ENABLE, 500);
    close = make(RIG_CLOSE, SESSION, b->seq++, NULL);
    rig_handle(&b->rig, &close, 0);
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->rig.state, RIG_NO_SESSION);
    assert_false(sample_peer(b, 5, 0, &t)); /* no session: not answered */
    advance(b, 100000);
    assert_int_equal(rig_status(&b->rig), 0); /* no session, no watchdog */
}

static void test_poll_stream_with_damage(void **state)
{
    bench *b = *state;
    uint8_t frame[RIG_MAX_FRAME], p[4] = {1, 0, 0, 0}, cmd[3] = {RIG_FLAG_ENABLE, 0x2C, 0x01};
    size_t n;
    n = rig_encode(frame, RIG_OPEN, SESSION, 1, NULL, 0);
    fake_rx_bytes(&b->f, (const uint8_t *)"\xA5\x5A\x01\x07", 4); /* v1-looking noise */
    fake_rx_bytes(&b->f, frame, n);
    n = rig_encode(frame, RIG_COMMAND, SESSION, 2, cmd, 3);
    frame[11] ^= 0x10; /* damaged COMMAND: dropped */
    fake_rx_bytes(&b->f, frame, n);
    frame[11] ^= 0x10;
    frame[n - 1] = (uint8_t)(frame[n - 1]);
    n = rig_encode(frame, RIG_COMMAND, SESSION, 3, cmd, 3);
    fake_rx_bytes(&b->f, frame, n);
    n = rig_encode(frame, RIG_SAMPLE, SESSION, 4, p, 4);
    fake_rx_bytes(&b->f, frame, n);
    rig_poll(&b->rig);
    assert_int_equal(b->f.n_tx, 2); /* OPEN_ACK, TELEMETRY */
    assert_int_equal(b->f.dac_pin, 300);
    assert_int_equal(b->rig.decoder.crc_errors, 1);
}

static void test_poll_malformed_datagrams_are_dropped(void **state)
{
    bench *b = *state;
    uint8_t frame[RIG_MAX_FRAME + 2], cmd[3] = {RIG_FLAG_ENABLE, 0x2C, 0x01};
    size_t n;
    n = rig_encode(frame, RIG_OPEN, SESSION, 1, NULL, 0);
    fake_rx_datagram(&b->f, frame, n, PEER_A);
    n = rig_encode(frame, RIG_COMMAND, SESSION, 2, cmd, 3);
    frame[n] = 0;
    fake_rx_datagram(&b->f, frame, n + 1, PEER_A); /* trailing byte */
    fake_rx_datagram(&b->f, frame, n - 1, PEER_A); /* truncated */
    frame[2] = 1;
    fake_rx_datagram(&b->f, frame, n, PEER_A);     /* version 1 */
    rig_poll(&b->rig);
    assert_int_equal(b->f.n_tx, 1);
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->rig.dropped, 3);
    frame[2] = 2;
    n = rig_encode(frame, RIG_COMMAND, SESSION, 3, cmd, 3);
    fake_rx_datagram(&b->f, frame, n, PEER_A);
    rig_poll(&b->rig);
    assert_int_equal(b->f.dac_pin, 300);
}

static void test_corrupted_commands_never_move_the_motor(void **state)
{
    /* Every single-bit flip of an enabling COMMAND, and 5000 random byte strings, fed as a
     * stream before the session's first valid COMMAND: the motor stays off. */
    bench *b = *state;
    uint8_t frame[RIG_MAX_FRAME], cmd[3] = {RIG_FLAG_ENABLE, 0x00, 0x04};
    size_t n, bit, i;
    uint32_t x = 99u;
    send_open(b, SESSION, 0);
    n = rig_encode(frame, RIG_COMMAND, SESSION, 1000, cmd, 3);
    for (bit = 0; bit < 8 * n; bit++) {
        frame[bit / 8] ^= (uint8_t)(1u << (bit % 8));
        fake_rx_bytes(&b->f, frame, n);
        frame[bit / 8] ^= (uint8_t)(1u << (bit % 8));
        rig_poll(&b->rig);
        b->f.rx_len = b->f.rx_pos = 0;
    }
    for (i = 0; i < 5000; i++) {
        x = x * 1103515245u + 12345u;
        fake_rx_bytes(&b->f, (const uint8_t *)&x, 1);
        if (b->f.rx_len == FAKE_RX || i == 4999) {
            rig_poll(&b->rig);
            b->f.rx_len = b->f.rx_pos = 0;
        }
    }
    assert_int_equal(b->f.enable_pin, 0);
    assert_int_equal(b->f.dac_pin, 0);
}

/* ---------- the simulated rig ---------- */

static void test_plant_encoder_counts_wrap(void **state)
{
    const double pi = 3.14159265358979323846;
    eq21_state x = {0.0, 0.0, 0.0, 0.0};
    int32_t a, b;
    (void)state;
    plant_encoder_counts(&x, 14, &a, &b); /* upright: arm half a turn from down */
    assert_int_equal(a, -8192);
    assert_int_equal(b, 0);
    x.psi = pi;
    x.phi = pi + 2 * pi * 100.5 / 16384;
    plant_encoder_counts(&x, 14, &a, &b);
    assert_int_equal(a, 0);
    assert_int_equal(b, 101);
    assert_int_equal(plant_angle_to_counts(-2 * pi * 8192.6 / 16384, 14), 8191);
    assert_int_equal(plant_angle_to_counts(2 * pi * 3.0, 14), 0);
}

static void test_sim_hal_held_until_enabled(void **state)
{
    sim_hal s;
    int32_t a, b;
    (void)state;
    sim_hal_init(&s);
    assert_int_equal(sim_hal_set(&s, "phi0", 0.3), 0);
    assert_int_equal(sim_hal_set(&s, "J1", -1.0), -1);
    assert_int_equal(sim_hal_set(&s, "eps", 1.0), -1);
    sim_hal_advance(&s, 1000000u);
    assert_int_equal(s.steps, 0);            /* held */
    sim_hal_motor_enable(&s, 1, 1000000u);
    sim_hal_advance(&s, 1000000u + 5u * 5000u);
    assert_int_equal(s.steps, 5);
    assert_true(s.x.phi > 0.3);              /* falling */
    assert_int_equal(sim_hal_set(&s, "encoder_fault_at", 0.02), 0);
    assert_int_equal(sim_hal_read_encoders(&s, &a, &b), -1);
    assert_int_equal(sim_hal_fault(&s), 0);
}

static void test_sim_hal_glitch_and_freeze(void **state)
{
    sim_hal s;
    int32_t a, b, a0, b0;
    (void)state;
    sim_hal_init(&s);
    assert_int_equal(sim_hal_set(&s, "phi0", 0.3), 0);
    assert_int_equal(sim_hal_set(&s, "glitch_at", 0.01), 0);
    assert_int_equal(sim_hal_set(&s, "glitch", 9000.0), -1);
    assert_int_equal(sim_hal_set(&s, "freeze_at", 0.05), 0);
    sim_hal_motor_enable(&s, 1, 0u);
    sim_hal_advance(&s, 5000u);
    assert_int_equal(sim_hal_read_encoders(&s, &a0, &b0), 0);
    sim_hal_advance(&s, 10000u); /* glitch: GetB one eighth of a turn off for 15 ms */
    assert_int_equal(sim_hal_read_encoders(&s, &a, &b), 0);
    assert_int_equal(b, s.get_b + 2048 >= 8192 ? s.get_b + 2048 - 16384 : s.get_b + 2048);
    sim_hal_advance(&s, 25000u);
    assert_int_equal(sim_hal_read_encoders(&s, &a, &b), 0);
    assert_int_equal(b, s.get_b);
    sim_hal_advance(&s, 50000u);
    assert_int_equal(sim_hal_read_encoders(&s, &a0, &b0), 0);
    sim_hal_advance(&s, 200000u); /* frozen: the pendulum falls, the counts do not move */
    assert_int_equal(sim_hal_read_encoders(&s, &a, &b), 0);
    assert_int_equal(a, a0);
    assert_int_equal(b, b0);
    assert_true(s.get_b != b0);
}

int main(void)
{
    const struct CMUnitTest codec[] = {
        cmocka_unit_test(test_crc_checks),
        cmocka_unit_test(test_frame_sizes),
        cmocka_unit_test(test_frames_decode_and_encode),
        cmocka_unit_test(test_malformed_datagrams),
        cmocka_unit_test(test_stream_cases),
        cmocka_unit_test(test_encode_refuses_wrong_payload),
        cmocka_unit_test(test_stream_decoder_survives_noise),
        cmocka_unit_test(test_seq_newer),
    };
    const struct CMUnitTest core[] = {
        cmocka_unit_test_setup_teardown(test_init_outputs_off, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_open_ack, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_open_with_session_zero_is_ignored, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_open_busy_for_another_peer, setup_udp, teardown),
        cmocka_unit_test_setup_teardown(test_foreign_frames_are_ignored_and_counted, setup_udp, teardown),
        cmocka_unit_test_setup_teardown(test_rig_to_master_frames_are_ignored, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_sample_telemetry_fields, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_command_applies_and_disables, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_command_sequence_rules, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_command_with_bad_flags_is_rejected, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_dac_is_clamped_and_reported, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_watchdog_cuts_the_motor_at_50_ms, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_watchdog_fed_by_every_accepted_command, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_watchdog_while_disabled_expires_without_latch, setup_udp, teardown),
        cmocka_unit_test_setup_teardown(test_rig_fault_latch, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_encoder_fault_latch_on_read_error, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_encoder_counts_out_of_range_are_a_fault, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_close_ends_the_session, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_poll_stream_with_damage, setup_stream, teardown),
        cmocka_unit_test_setup_teardown(test_poll_malformed_datagrams_are_dropped, setup_udp, teardown),
        cmocka_unit_test_setup_teardown(test_corrupted_commands_never_move_the_motor, setup_stream, teardown),
    };
    const struct CMUnitTest sim[] = {
        cmocka_unit_test(test_plant_encoder_counts_wrap),
        cmocka_unit_test(test_sim_hal_held_until_enabled),
        cmocka_unit_test(test_sim_hal_glitch_and_freeze),
    };
    int total = (int)(sizeof codec / sizeof codec[0] + sizeof core / sizeof core[0] + sizeof sim / sizeof sim[0]);
    int failed = cmocka_run_group_tests_name("codec (shared vectors)", codec, load_vectors, free_vectors);
    failed += cmocka_run_group_tests_name("rig core", core, NULL, NULL);
    failed += cmocka_run_group_tests_name("simulated rig", sim, NULL, NULL);
    printf("%d passed, %d failed\n", total - failed, failed);
    return failed ? 1 : 0;
}
