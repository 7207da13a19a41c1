/* The rig side of rig protocol v2; see rig_core.h. Section numbers refer to docs/rig_protocol.md. */
#include "rig_core.h"

static uint32_t now(const rig_core *rig)
{
    return rig->hal->micros(rig->hal->ctx);
}

uint16_t rig_status(const rig_core *rig)
{
    return (uint16_t)(rig->latched | (rig->enabled ? RIG_STATUS_ENABLED : 0u)
                      | (rig->dac_clamped ? RIG_STATUS_DAC_CLAMPED : 0u));
}

static void log_event(const rig_core *rig, rig_event_kind kind, int32_t seq)
{
    rig_event e;
    if (!rig->hal->log_event)
        return;
    e.kind = kind;
    e.time_us = now(rig);
    e.seq = seq;
    e.enabled = rig->enabled;
    e.dac = rig->dac;
    e.status = rig_status(rig);
    rig->hal->log_event(rig->hal->ctx, &e);
}

/* Drive the outputs. Disabling: the DAC to 0 V first, then the enable line; enabling: the
 * line at 0 V first, then the code, so the motor never sees a step from a stale code. */
static void apply(rig_core *rig, int enabled, int16_t dac)
{
    const rig_hal *hal = rig->hal;
    if (!enabled)
        dac = 0;
    if (enabled != rig->enabled) {
        hal->write_dac(hal->ctx, 0);
        hal->motor_enable(hal->ctx, enabled);
    }
    hal->write_dac(hal->ctx, dac);
    rig->enabled = enabled;
    rig->dac = dac;
}

static void latch(rig_core *rig, uint16_t bit, rig_event_kind kind)
{
    if (rig->latched & bit)
        return;
    rig->latched |= bit;
    apply(rig, 0, 0);
    log_event(rig, kind, -1);
}

static uint16_t saturating_inc(uint16_t v)
{
    return v == 0xFFFFu ? v : (uint16_t)(v + 1u);
}

void rig_init(rig_core *rig, const rig_hal *hal)
{
    rig->hal = hal;
    rig_decoder_init(&rig->decoder);
    rig->state = RIG_NO_SESSION;
    rig->owner = 0;
    rig->owner_peer = 0;
    rig->cmd_seq = 0;
    rig->foreign = 0;
    rig->rejected = 0;
    rig->watchdog_ms = RIG_WATCHDOG_MS;
    rig->latched = 0;
    rig->dac_clamped = 0;
    rig->enabled = 1; /* so that apply() drives both outputs off */
    apply(rig, 0, 0);
    rig->get_a = 0;
    rig->get_b = 0;
    rig->last_accept_us = now(rig);
    rig->next_cycle_us = rig->last_accept_us + RIG_CYCLE_US;
    rig->cycles = 0;
    rig->dropped = 0;
}

/* Read both encoders: 0, or -1 after latching ENCODER_FAULT (a failed read or a count
 * outside the 14-bit range, which the rig must never send: section 3). */
static int read_encoders(rig_core *rig)
{
    int32_t a = 0, b = 0;
    if (rig->hal->read_encoders(rig->hal->ctx, &a, &b) != 0 || a < RIG_COUNT_MIN || a > RIG_COUNT_MAX
        || b < RIG_COUNT_MIN || b > RIG_COUNT_MAX) {
        latch(rig, RIG_STATUS_ENCODER_FAULT, RIG_EVENT_ENCODER_FAULT);
        return -1;
    }
    rig->get_a = a;
    rig->get_b = b;
    return 0;
}

static void send(rig_core *rig, uint8_t type, uint32_t session, uint16_t seq, const uint8_t *payload, size_t n)
{
    uint8_t frame[RIG_MAX_FRAME];
    size_t size = rig_encode(frame, type, session, seq, payload, n);
    rig->hal->transport_write(rig->hal->ctx, frame, size);
}

static void open_ack(rig_core *rig, const rig_frame *f, uint8_t result, uint16_t prior_status)
{
    uint8_t p[RIG_OPEN_ACK_SIZE];
    p[0] = result;
    rig_put_u16(p + 1, prior_status);
    rig_put_u16(p + 3, rig->watchdog_ms);
    rig_put_u16(p + 5, RIG_DEADLINE_US);
    p[7] = RIG_ENCODER_BITS;
    p[8] = RIG_DAC_BITS;
    send(rig, RIG_OPEN_ACK, f->session, f->seq, p, sizeof p);
}

/* Section 4: OPEN. */
static void handle_open(rig_core *rig, const rig_frame *f, uint64_t peer)
{
    uint16_t prior = rig_status(rig);
    if (f->session == 0)
        return; /* 0 is never a valid session: not an OPEN the rig can grant */
    if (rig->state == RIG_ACTIVE && peer != rig->owner_peer) {
        rig->foreign = saturating_inc(rig->foreign);
        open_ack(rig, f, RIG_OPEN_BUSY, prior);
        return;
    }
    apply(rig, 0, 0);
    rig->latched &= (uint16_t)~RIG_STATUS_WATCHDOG;
    rig->owner = f->session;
    rig->owner_peer = peer;
    rig->cmd_seq = f->seq;
    rig->foreign = 0;
    rig->rejected = 0;
    rig->last_accept_us = now(rig);
    rig->state = RIG_ACTIVE;
    open_ack(rig, f, RIG_OPEN_ACCEPTED, prior);
    log_event(rig, RIG_EVENT_OPEN, f->seq);
}

/* Section 7: SAMPLE -> TELEMETRY. */
static void handle_sample(rig_core *rig, const rig_frame *f)
{
    uint8_t p[RIG_TELEMETRY_SIZE];
    uint32_t t = now(rig);
    (void)read_encoders(rig); /* on failure ENCODER_FAULT is set and the last counts are sent */
    rig_put_u32(p, rig_get_u32(f->payload));
    rig_put_u16(p + 4, rig_status(rig));
    rig_put_u16(p + 6, (uint16_t)(int16_t)rig->get_a);
    rig_put_u16(p + 8, (uint16_t)(int16_t)rig->get_b);
    rig_put_u16(p + 10, (uint16_t)rig->dac);
    rig_put_u16(p + 12, rig->cmd_seq);
    rig_put_u32(p + 14, t);
    rig_put_u16(p + 18, rig->foreign);
    rig_put_u16(p + 20, rig->rejected);
    send(rig, RIG_TELEMETRY, f->session, f->seq, p, sizeof p);
}

/* Section 6: COMMAND. */
static void handle_command(rig_core *rig, const rig_frame *f)
{
    uint8_t flags = f->payload[0];
    int16_t code = (int16_t)rig_get_u16(f->payload + 1);
    int16_t clamped = code < RIG_DAC_MIN ? RIG_DAC_MIN : (code > RIG_DAC_MAX ? RIG_DAC_MAX : code);
    if (rig->state != RIG_ACTIVE || !rig_seq_newer(f->seq, rig->cmd_seq) || (flags & ~RIG_FLAGS_KNOWN)
        || (flags & RIG_FLAG_CLEAR_FAULTS && flags & RIG_FLAG_ENABLE)) {
        rig->rejected = saturating_inc(rig->rejected);
        log_event(rig, RIG_EVENT_REJECTED, f->seq);
        return;
    }
    rig->cmd_seq = f->seq;
    rig->last_accept_us = now(rig);
    if (flags & RIG_FLAG_CLEAR_FAULTS) {
        int32_t a, b;
        if (!rig->hal->rig_fault(rig->hal->ctx))
            rig->latched &= (uint16_t)~RIG_STATUS_RIG_FAULT;
        if (rig->hal->read_encoders(rig->hal->ctx, &a, &b) == 0 && a >= RIG_COUNT_MIN && a <= RIG_COUNT_MAX
            && b >= RIG_COUNT_MIN && b <= RIG_COUNT_MAX)
            rig->latched &= (uint16_t)~RIG_STATUS_ENCODER_FAULT;
    }
    rig->dac_clamped = clamped != code;
    apply(rig, (flags & RIG_FLAG_ENABLE) && !rig->latched, clamped);
    log_event(rig, RIG_EVENT_COMMAND, f->seq);
}

static void handle_close(rig_core *rig, const rig_frame *f)
{
    apply(rig, 0, 0);
    rig->state = RIG_NO_SESSION;
    log_event(rig, RIG_EVENT_CLOSE, f->seq);
}

void rig_handle(rig_core *rig, const rig_frame *f, uint64_t peer)
{
    if (f->type == RIG_OPEN) {
        handle_open(rig, f, peer);
        return;
    }
    if (f->type != RIG_SAMPLE && f->type != RIG_COMMAND && f->type != RIG_CLOSE)
        return; /* a rig -> master frame: ignored */
    if (rig->state == RIG_NO_SESSION || f->session != rig->owner || peer != rig->owner_peer) {
        if (rig->state != RIG_NO_SESSION)
            rig->foreign = saturating_inc(rig->foreign);
        return;
    }
    if (f->type == RIG_SAMPLE)
        handle_sample(rig, f);
    else if (f->type == RIG_COMMAND)
        handle_command(rig, f);
    else
        handle_close(rig, f);
}

static void check_watchdog(rig_core *rig)
{
    if (rig->state != RIG_ACTIVE || (uint32_t)(now(rig) - rig->last_accept_us) < rig->watchdog_ms * 1000u)
        return;
    rig->state = RIG_EXPIRED;
    if (rig->enabled)
        latch(rig, RIG_STATUS_WATCHDOG, RIG_EVENT_WATCHDOG);
    else
        log_event(rig, RIG_EVENT_EXPIRED, -1);
}

/* The 5 ms cycle: the encoders must stay readable even while nobody samples them. */
static void cycle(rig_core *rig)
{
    rig->cycles++;
    (void)read_encoders(rig);
}

void rig_poll(rig_core *rig)
{
    uint8_t chunk[RIG_MAX_FRAME + 1]; /* one byte more than a frame: longer datagrams stay bad_length */
    size_t n, i;
    uint64_t peer = 0;
    rig_frame frame;
    while ((n = rig->hal->transport_read(rig->hal->ctx, chunk, sizeof chunk, &peer)) > 0) {
        if (rig->hal->datagrams) {
            if (rig_decode_datagram(chunk, n, &frame) == RIG_OK)
                rig_handle(rig, &frame, peer);
            else
                rig->dropped++;
            continue;
        }
        for (i = 0; i < n; i++) {
            rig_decoder_feed(&rig->decoder, chunk[i]);
            while (rig_decoder_next(&rig->decoder, &frame))
                rig_handle(rig, &frame, 0);
        }
    }
    if (rig->hal->rig_fault(rig->hal->ctx)) /* 0 V at once: checked on every poll */
        latch(rig, RIG_STATUS_RIG_FAULT, RIG_EVENT_RIG_FAULT);
    check_watchdog(rig);
    if ((int32_t)(now(rig) - rig->next_cycle_us) >= 0) {
        rig->next_cycle_us += RIG_CYCLE_US;
        if ((int32_t)(now(rig) - rig->next_cycle_us) >= 0) /* fell behind (debugger halt): resynchronise */
            rig->next_cycle_us = now(rig) + RIG_CYCLE_US;
        cycle(rig);
    }
}
