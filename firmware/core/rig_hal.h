/*
 * The hardware abstraction the rig core runs on. A board provides one const rig_hal;
 * the core never touches hardware otherwise. All functions are called from the main
 * loop only (none from interrupts), so a HAL needs no locking beyond its own ISR/FIFO.
 */
#ifndef RIG_HAL_H
#define RIG_HAL_H

#include <stddef.h>
#include <stdint.h>

/* What happened, for the rig's event log (rig_event.kind). */
typedef enum {
    RIG_EVENT_COMMAND,   /* a valid COMMAND was applied */
    RIG_EVENT_WATCHDOG,  /* the watchdog cut the motor */
    RIG_EVENT_RIG_FAULT, /* the rig fault input latched RIG_FAULT */
    RIG_EVENT_ENCODER_FAULT, /* an encoder read failed or was out of range */
    RIG_EVENT_OPEN,      /* an OPEN was accepted: a new session */
    RIG_EVENT_CLOSE,     /* the owner closed the session */
    RIG_EVENT_EXPIRED,   /* the watchdog expired a session whose driver was already disabled */
    RIG_EVENT_REJECTED   /* a COMMAND of the owner was rejected (not newer, bad flags, expired session) */
} rig_event_kind;

typedef struct {
    rig_event_kind kind;
    uint32_t time_us;    /* rig time (HAL microseconds) */
    int32_t seq;         /* the frame's sequence number, -1 when none */
    int enabled;         /* the motor driver after the event */
    int16_t dac;         /* DAC code applied after the event */
    uint16_t status;     /* status word after the event */
} rig_event;

typedef struct {
    /* Monotonic microseconds; wraps modulo 2^32 (the core only takes differences). */
    uint32_t (*micros)(void *ctx);
    /* Latest encoder counts GetA (arm, 0 down) and GetB (pendulum relative to the arm,
     * 0 aligned), 14 bits per turn, -8192 .. 8191. Returns 0, or non-zero when an encoder
     * could not be read (line receiver alarm, bus error). */
    int (*read_encoders)(void *ctx, int32_t *get_a, int32_t *get_b);
    /* Output DAC code -2048 .. 2047 (-5 .. +5 V after the amplifier); the core clamps. */
    void (*write_dac)(void *ctx, int16_t code);
    /* Motor driver enable line. */
    void (*motor_enable)(void *ctx, int on);
    /* The rig's own fault input (driver fault, supply, limit switch): non-zero = fault. */
    int (*rig_fault)(void *ctx);
    /* Non-blocking transport read: copy up to max received bytes and return how many (0: none).
     * With datagrams set, one call returns exactly one whole datagram (longer ones are
     * truncated to max, which the core then drops as bad_length) and *peer identifies its
     * source (e.g. IPv4 address << 16 | port); on a byte stream *peer is always 0. */
    size_t (*transport_read)(void *ctx, uint8_t *buf, size_t max, uint64_t *peer);
    /* Send one frame: on UDP to the source of the datagram last read. */
    void (*transport_write)(void *ctx, const uint8_t *buf, size_t n);
    /* Optional (may be NULL): record an event in the rig's log. */
    void (*log_event)(void *ctx, const rig_event *event);
    void *ctx;
    int datagrams; /* 1: the transport carries datagrams (UDP), 0: a byte stream (serial) */
} rig_hal;

#endif
