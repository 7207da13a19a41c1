/* A scripted HAL for the host tests: settable clock, encoders and fault input; records the outputs and the frames sent. */
#ifndef FAKE_HAL_H
#define FAKE_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "rig_core.h"

#define FAKE_RX 4096
#define FAKE_TX 64

typedef struct {
    uint32_t now_us;
    int32_t a, b;
    int read_fails;
    int fault_input;
    int16_t dac_pin;     /* last DAC write */
    int enable_pin;
    int dac_writes;
    int enabled_with_nonzero_dac; /* an enable edge while the DAC held a non-zero code */
    /* input: bytes (stream) or datagrams (lengths) */
    uint8_t rx[FAKE_RX];
    size_t rx_len, rx_pos;
    size_t dgram_len[64];
    uint64_t dgram_peer[64];
    size_t n_dgrams, dgram_pos;
    /* output frames */
    uint8_t tx[FAKE_TX][RIG_MAX_FRAME];
    size_t tx_len[FAKE_TX];
    size_t n_tx;
    int events[64];
    size_t n_events;
    rig_hal hal;
} fake_hal;

void fake_init(fake_hal *f, int datagrams);
/* Queue stream bytes or one datagram from peer. */
void fake_rx_bytes(fake_hal *f, const uint8_t *data, size_t n);
void fake_rx_datagram(fake_hal *f, const uint8_t *data, size_t n, uint64_t peer);

#endif
