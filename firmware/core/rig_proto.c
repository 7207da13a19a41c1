/* Frame codec of rig protocol v2; see rig_proto.h. */
#include "rig_proto.h"

#include <string.h>

uint16_t rig_crc16(const uint8_t *data, size_t n)
{
    /* Bitwise rather than a 512-byte table: at most 34 bytes per frame, a few hundred frames/s. */
    uint16_t crc = 0xFFFFu;
    size_t i;
    int bit;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; bit++)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

int rig_payload_size(uint8_t type)
{
    switch (type) {
    case RIG_OPEN:
    case RIG_CLOSE:
        return 0;
    case RIG_OPEN_ACK:
        return RIG_OPEN_ACK_SIZE;
    case RIG_SAMPLE:
        return RIG_SAMPLE_SIZE;
    case RIG_TELEMETRY:
        return RIG_TELEMETRY_SIZE;
    case RIG_COMMAND:
        return RIG_COMMAND_SIZE;
    default:
        return -1;
    }
}

void rig_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

void rig_put_u32(uint8_t *p, uint32_t v)
{
    rig_put_u16(p, (uint16_t)(v & 0xFFFFu));
    rig_put_u16(p + 2, (uint16_t)(v >> 16));
}

uint16_t rig_get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

uint32_t rig_get_u32(const uint8_t *p)
{
    return (uint32_t)rig_get_u16(p) | ((uint32_t)rig_get_u16(p + 2) << 16);
}

int rig_seq_newer(uint16_t s, uint16_t last)
{
    uint16_t d = (uint16_t)(s - last);
    return d >= 1u && d <= 0x7FFFu;
}

size_t rig_encode(uint8_t *out, uint8_t type, uint32_t session, uint16_t seq, const uint8_t *payload,
                  size_t length)
{
    int size = rig_payload_size(type);
    size_t n;
    if (size < 0 || (size_t)size != length)
        return 0;
    out[0] = RIG_SYNC0;
    out[1] = RIG_SYNC1;
    out[2] = RIG_VERSION;
    out[3] = type;
    rig_put_u32(out + 4, session);
    rig_put_u16(out + 8, seq);
    if (length)
        memcpy(out + RIG_HEADER_SIZE, payload, length);
    n = RIG_HEADER_SIZE + length;
    rig_put_u16(out + n, rig_crc16(out, n));
    return n + RIG_CRC_SIZE;
}

/* Fill *out from a frame of known type and size whose CRC was checked. */
static void unpack(const uint8_t *raw, size_t payload, rig_frame *out)
{
    out->type = raw[3];
    out->session = rig_get_u32(raw + 4);
    out->seq = rig_get_u16(raw + 8);
    out->length = (uint8_t)payload;
    memcpy(out->payload, raw + RIG_HEADER_SIZE, payload);
}

rig_verdict rig_decode_datagram(const uint8_t *data, size_t n, rig_frame *out)
{
    int size;
    if (n < RIG_MIN_FRAME)
        return RIG_SHORT;
    if (data[0] != RIG_SYNC0 || data[1] != RIG_SYNC1)
        return RIG_BAD_SYNC;
    if (data[2] != RIG_VERSION)
        return RIG_BAD_VERSION;
    size = rig_payload_size(data[3]);
    if (size < 0)
        return RIG_UNKNOWN_TYPE;
    if (n != RIG_HEADER_SIZE + (size_t)size + RIG_CRC_SIZE)
        return RIG_BAD_LENGTH;
    if (rig_get_u16(data + n - RIG_CRC_SIZE) != rig_crc16(data, n - RIG_CRC_SIZE))
        return RIG_BAD_CRC;
    unpack(data, (size_t)size, out);
    return RIG_OK;
}

void rig_decoder_init(rig_decoder *d)
{
    memset(d, 0, sizeof *d);
}

void rig_decoder_feed(rig_decoder *d, uint8_t byte)
{
    /* rig_decoder_next leaves fewer than RIG_MAX_FRAME bytes behind, so there is room. */
    if (d->n < RIG_MAX_FRAME)
        d->buf[d->n++] = byte;
    else
        d->skipped_bytes++;
}

static void discard(rig_decoder *d, size_t count)
{
    memmove(d->buf, d->buf + count, d->n - count);
    d->n -= count;
    d->skipped_bytes += (uint32_t)count;
}

int rig_decoder_next(rig_decoder *d, rig_frame *out)
{
    for (;;) {
        size_t start = 0, total;
        int size;
        /* the next sync word, or a lone 0xA5 at the end that may start one */
        while (start < d->n && !(d->buf[start] == RIG_SYNC0 && (start + 1 == d->n || d->buf[start + 1] == RIG_SYNC1)))
            start++;
        if (start)
            discard(d, start);
        if (d->n < 4)
            return 0;
        size = d->buf[2] == RIG_VERSION ? rig_payload_size(d->buf[3]) : -1;
        if (size < 0) {
            discard(d, 1);
            continue;
        }
        total = RIG_HEADER_SIZE + (size_t)size + RIG_CRC_SIZE;
        if (d->n < total)
            return 0;
        if (rig_get_u16(d->buf + total - RIG_CRC_SIZE) != rig_crc16(d->buf, total - RIG_CRC_SIZE)) {
            d->crc_errors++;
            discard(d, 1);
            continue;
        }
        unpack(d->buf, (size_t)size, out);
        memmove(d->buf, d->buf + total, d->n - total);
        d->n -= total;
        return 1;
    }
}
