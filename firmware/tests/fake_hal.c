#include "fake_hal.h"

#include <string.h>

static uint32_t f_micros(void *ctx)
{
    return ((fake_hal *)ctx)->now_us;
}

static int f_read(void *ctx, int32_t *a, int32_t *b)
{
    fake_hal *f = ctx;
    if (f->read_fails)
        return -1;
    *a = f->a;
    *b = f->b;
    return 0;
}

static void f_dac(void *ctx, int16_t code)
{
    fake_hal *f = ctx;
    f->dac_pin = code;
    f->dac_writes++;
}

static void f_enable(void *ctx, int on)
{
    fake_hal *f = ctx;
    if (on && !f->enable_pin && f->dac_pin != 0)
        f->enabled_with_nonzero_dac = 1;
    f->enable_pin = on;
}

static int f_fault(void *ctx)
{
    return ((fake_hal *)ctx)->fault_input;
}

static size_t f_rx(void *ctx, uint8_t *buf, size_t max, uint64_t *peer)
{
    fake_hal *f = ctx;
    size_t n;
    *peer = 0;
    if (f->hal.datagrams) {
        if (f->dgram_pos == f->n_dgrams)
            return 0;
        n = f->dgram_len[f->dgram_pos];
        *peer = f->dgram_peer[f->dgram_pos++];
        if (n > max)
            n = max;
        memcpy(buf, f->rx + f->rx_pos, n);
        f->rx_pos += f->dgram_len[f->dgram_pos - 1];
        return n;
    }
    n = f->rx_len - f->rx_pos;
    if (n > 7)
        n = 7; /* odd chunk sizes: frames split across reads */
    if (n > max)
        n = max;
    memcpy(buf, f->rx + f->rx_pos, n);
    f->rx_pos += n;
    return n;
}

static void f_tx(void *ctx, const uint8_t *buf, size_t n)
{
    fake_hal *f = ctx;
    if (f->n_tx < FAKE_TX) {
        memcpy(f->tx[f->n_tx], buf, n);
        f->tx_len[f->n_tx++] = n;
    }
}

static void f_log(void *ctx, const rig_event *e)
{
    fake_hal *f = ctx;
    if (f->n_events < 64)
        f->events[f->n_events++] = (int)e->kind;
}

void fake_init(fake_hal *f, int datagrams)
{
    memset(f, 0, sizeof *f);
    f->now_us = 1000000u;
    f->hal.micros = f_micros;
    f->hal.read_encoders = f_read;
    f->hal.write_dac = f_dac;
    f->hal.motor_enable = f_enable;
    f->hal.rig_fault = f_fault;
    f->hal.transport_read = f_rx;
    f->hal.transport_write = f_tx;
    f->hal.log_event = f_log;
    f->hal.ctx = f;
    f->hal.datagrams = datagrams;
}

void fake_rx_bytes(fake_hal *f, const uint8_t *data, size_t n)
{
    memcpy(f->rx + f->rx_len, data, n);
    f->rx_len += n;
}

void fake_rx_datagram(fake_hal *f, const uint8_t *data, size_t n, uint64_t peer)
{
    memcpy(f->rx + f->rx_len, data, n);
    f->rx_len += n;
    f->dgram_len[f->n_dgrams] = n;
    f->dgram_peer[f->n_dgrams++] = peer;
}
