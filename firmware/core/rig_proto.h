/*
 * Frame codec of rig protocol v2 (docs/rig_protocol.md, sections 2 and 11):
 * sync A5 5A | version 2 | type | session u32 | seq u16 | payload | CRC-16/CCITT-FALSE,
 * little-endian. UDP: one frame per datagram (rig_decode_datagram). Serial: a byte stream
 * (rig_decoder). No dynamic memory: the stream decoder holds at most one frame's bytes.
 */
#ifndef RIG_PROTO_H
#define RIG_PROTO_H

#include <stddef.h>
#include <stdint.h>

#define RIG_VERSION 2u
#define RIG_SYNC0 0xA5u
#define RIG_SYNC1 0x5Au
#define RIG_HEADER_SIZE 10u /* sync (2), version (1), type (1), session (4), seq (2) */
#define RIG_CRC_SIZE 2u
#define RIG_MAX_PAYLOAD 22u /* TELEMETRY */
#define RIG_MIN_FRAME (RIG_HEADER_SIZE + RIG_CRC_SIZE)
#define RIG_MAX_FRAME (RIG_HEADER_SIZE + RIG_MAX_PAYLOAD + RIG_CRC_SIZE)

/* Frame types (section 2.2). */
#define RIG_OPEN 0x10u
#define RIG_OPEN_ACK 0x90u
#define RIG_SAMPLE 0x01u
#define RIG_TELEMETRY 0x81u
#define RIG_COMMAND 0x02u
#define RIG_CLOSE 0x03u

/* Payload sizes. */
#define RIG_OPEN_ACK_SIZE 9u
#define RIG_SAMPLE_SIZE 4u
#define RIG_TELEMETRY_SIZE 22u
#define RIG_COMMAND_SIZE 3u

/* OPEN_ACK results. */
#define RIG_OPEN_ACCEPTED 0u
#define RIG_OPEN_VERSION_UNSUPPORTED 1u
#define RIG_OPEN_BUSY 2u

/* COMMAND flags; bits 2-7 must be 0. */
#define RIG_FLAG_ENABLE 0x01u
#define RIG_FLAG_CLEAR_FAULTS 0x02u
#define RIG_FLAGS_KNOWN (RIG_FLAG_ENABLE | RIG_FLAG_CLEAR_FAULTS)

/* Status word (section 7). */
#define RIG_STATUS_ENABLED 0x0001u
#define RIG_STATUS_WATCHDOG 0x0002u
#define RIG_STATUS_RIG_FAULT 0x0004u
#define RIG_STATUS_ENCODER_FAULT 0x0008u
#define RIG_STATUS_DAC_CLAMPED 0x0010u
#define RIG_STATUS_LATCHED (RIG_STATUS_WATCHDOG | RIG_STATUS_RIG_FAULT | RIG_STATUS_ENCODER_FAULT)

/* Datagram verdicts (section 2.3), in checking order. */
typedef enum {
    RIG_OK = 0,
    RIG_SHORT,
    RIG_BAD_SYNC,
    RIG_BAD_VERSION,
    RIG_UNKNOWN_TYPE,
    RIG_BAD_LENGTH,
    RIG_BAD_CRC
} rig_verdict;

typedef struct {
    uint8_t type;
    uint32_t session;
    uint16_t seq;
    uint8_t length; /* payload bytes */
    uint8_t payload[RIG_MAX_PAYLOAD];
} rig_frame;

typedef struct {
    uint8_t buf[RIG_MAX_FRAME];
    size_t n;
    uint32_t crc_errors;    /* CRC mismatches */
    uint32_t skipped_bytes; /* bytes not part of a valid frame */
} rig_decoder;

/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial 0xFFFF, no reflection, no final XOR. */
uint16_t rig_crc16(const uint8_t *data, size_t n);

/* Payload size of a frame type, or -1 for an unknown type. */
int rig_payload_size(uint8_t type);

/* Encode a frame into out (room for RIG_MAX_FRAME bytes); returns its size, or 0 when the
 * type is unknown or length is not the type's payload size. */
size_t rig_encode(uint8_t *out, uint8_t type, uint32_t session, uint16_t seq, const uint8_t *payload,
                  size_t length);

/* Decode one UDP datagram, which must be exactly one frame; *out is filled on RIG_OK. */
rig_verdict rig_decode_datagram(const uint8_t *data, size_t n, rig_frame *out);

void rig_decoder_init(rig_decoder *d);
/* Append one received byte; then call rig_decoder_next until it returns 0. */
void rig_decoder_feed(rig_decoder *d, uint8_t byte);
/* The next complete valid frame: 1 and *out filled, or 0 when more bytes are needed. */
int rig_decoder_next(rig_decoder *d, rig_frame *out);

/* newer(s, last): (s - last) mod 65536 in 1 .. 32767 (section 5). */
int rig_seq_newer(uint16_t s, uint16_t last);

/* Little-endian field access. */
void rig_put_u16(uint8_t *p, uint16_t v);
void rig_put_u32(uint8_t *p, uint32_t v);
uint16_t rig_get_u16(const uint8_t *p);
uint32_t rig_get_u32(const uint8_t *p);

#endif
