/*
 * The rig side of rig protocol v2 (docs/rig_protocol.md): sessions (OPEN / OPEN_ACK /
 * CLOSE, foreign frames), sequence numbers, SAMPLE -> TELEMETRY, COMMAND with DAC clamping,
 * the watchdog, the fault latches and the status word, and a 5 ms housekeeping cycle
 * (rig fault input, encoder health).
 *
 * Usage: rig_init once, then call rig_poll from the main loop whenever bytes may have
 * arrived and at least every 1 ms (the watchdog resolution). The core allocates nothing;
 * all its state is the rig_core struct.
 */
#ifndef RIG_CORE_H
#define RIG_CORE_H

#include <stdint.h>

#include "rig_hal.h"
#include "rig_proto.h"

#define RIG_ENCODER_BITS 14
#define RIG_DAC_BITS 12
#define RIG_DAC_MIN (-2048)
#define RIG_DAC_MAX 2047
#define RIG_COUNT_MIN (-8192)
#define RIG_COUNT_MAX 8191
#define RIG_CYCLE_US 5000u
#define RIG_WATCHDOG_MS 50u
#define RIG_DEADLINE_US 1000u

typedef enum { RIG_NO_SESSION, RIG_ACTIVE, RIG_EXPIRED } rig_session_state;

typedef struct {
    const rig_hal *hal;
    rig_decoder decoder;      /* serial framing */
    /* session (section 4) */
    rig_session_state state;
    uint32_t owner;           /* session id */
    uint64_t owner_peer;      /* transport address of the OPEN */
    uint16_t cmd_seq;         /* last accepted COMMAND's seq (the OPEN's before the first) */
    uint16_t foreign;         /* saturating counters reported in TELEMETRY */
    uint16_t rejected;
    uint32_t last_accept_us;  /* watchdog timer: OPEN or the last accepted COMMAND */
    uint16_t watchdog_ms;     /* RIG_WATCHDOG_MS; OPEN_ACK reports it */
    /* outputs and status (sections 6, 7) */
    uint16_t latched;         /* WATCHDOG | RIG_FAULT | ENCODER_FAULT */
    int dac_clamped;          /* DAC_CLAMPED state bit */
    int enabled;              /* driver enabled */
    int16_t dac;              /* code output now */
    int32_t get_a, get_b;     /* last counts read */
    /* housekeeping */
    uint32_t next_cycle_us;
    uint32_t cycles;
    uint32_t dropped;         /* datagrams dropped by their verdict */
} rig_core;

/* Initialise: no session, driver disabled at 0 V, nothing latched. */
void rig_init(rig_core *rig, const rig_hal *hal);

/* Read the transport, handle the frames, run the watchdog, and the 5 ms cycle when due. */
void rig_poll(rig_core *rig);

/* Handle one decoded frame from transport address peer (rig_poll calls it; the host tests too). */
void rig_handle(rig_core *rig, const rig_frame *frame, uint64_t peer);

/* The status word (section 7). */
uint16_t rig_status(const rig_core *rig);

#endif
