/*
 * rig-sim: the firmware core (core/) on a simulated HAL (sim/: the eq. 2.1 plant) as a
 * host process, speaking the rig protocol over a pseudo-terminal or UDP on 127.0.0.1.
 *
 *   rig-sim (--pty | --udp HOST:PORT) [--set NAME=VALUE]... [--inject KIND@TIME[=VALUE]]...
 *           [--log CSV] [--duration S] [--watchdog-ms MS]
 *
 * --inject as the rig emulator's, TIME in s of plant time (from the first enable): fault (the
 * rig fault input), encoder (encoder reads fail), glitch[=COUNTS] (GetB jumps for 15 ms),
 * freeze (counts frozen), and on the transport drop (TELEMETRY not sent), corrupt (its CRC
 * damaged), delay=MS (TELEMETRY sent MS later).
 *
 * Prints one line "rig-sim: listening on serial:/dev/pts/N" (or udp:HOST:PORT) and serves
 * until SIGINT/SIGTERM or --duration. The log has the columns of the Python emulator's
 * (time,event,seq,enabled,dac,status), time the host's CLOCK_MONOTONIC in s (the rig clock
 * is its low 32 bits in microseconds). Bad options: one line on stderr, exit 2.
 */
#define _DEFAULT_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pty.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "rig_core.h"
#include "sim_hal.h"

typedef struct {
    sim_hal sim;
    int fd;            /* pty master or UDP socket */
    int slave;         /* pty slave kept open so that a closing master is no hang-up; -1 for UDP */
    int udp;
    struct sockaddr_in peer;
    int have_peer;
    FILE *log;
    /* transport faults (plant time, us; -1 never) and the frames held back by delay */
    int64_t drop_at_us, corrupt_at_us, delay_at_us;
    uint32_t delay_us;
    struct { uint32_t due_us; size_t n; uint8_t bytes[RIG_MAX_FRAME]; } held[32];
    size_t n_held;
} host_ctx;

static volatile sig_atomic_t running = 1;

static void on_signal(int sig)
{
    (void)sig;
    running = 0;
}

static uint32_t host_micros(void *ctx)
{
    struct timespec ts;
    (void)ctx;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u);
}

static int host_read_encoders(void *ctx, int32_t *a, int32_t *b)
{
    host_ctx *h = ctx;
    sim_hal_advance(&h->sim, host_micros(ctx));
    return sim_hal_read_encoders(&h->sim, a, b);
}

static void host_write_dac(void *ctx, int16_t code)
{
    host_ctx *h = ctx;
    sim_hal_write_dac(&h->sim, code, host_micros(ctx));
}

static void host_motor_enable(void *ctx, int on)
{
    host_ctx *h = ctx;
    sim_hal_motor_enable(&h->sim, on, host_micros(ctx));
}

static int host_rig_fault(void *ctx)
{
    host_ctx *h = ctx;
    return sim_hal_fault(&h->sim);
}

static size_t host_read(void *ctx, uint8_t *buf, size_t max, uint64_t *peer)
{
    host_ctx *h = ctx;
    ssize_t n;
    *peer = 0;
    if (h->udp) {
        socklen_t len = sizeof h->peer;
        n = recvfrom(h->fd, buf, max, MSG_TRUNC, (struct sockaddr *)&h->peer, &len);
        if (n >= 0) {
            h->have_peer = 1;
            *peer = (uint64_t)ntohl(h->peer.sin_addr.s_addr) << 16 | ntohs(h->peer.sin_port);
            if ((size_t)n > max)
                n = (ssize_t)max; /* truncated: the core drops it as bad_length */
        }
    } else {
        n = read(h->fd, buf, max);
    }
    return n > 0 ? (size_t)n : 0;
}

static void send_now(host_ctx *h, const uint8_t *buf, size_t n)
{
    if (h->udp) {
        if (h->have_peer)
            (void)sendto(h->fd, buf, n, 0, (const struct sockaddr *)&h->peer, sizeof h->peer);
    } else {
        (void)write(h->fd, buf, n);
    }
}

static int from(int64_t at_us, int64_t t)
{
    return at_us >= 0 && t >= at_us;
}

static void host_write(void *ctx, const uint8_t *buf, size_t n)
{
    host_ctx *h = ctx;
    int64_t t = sim_hal_time_us(&h->sim);
    uint8_t frame[RIG_MAX_FRAME];
    if (n > sizeof frame || buf[3] != RIG_TELEMETRY) {
        send_now(h, buf, n);
        return;
    }
    if (from(h->drop_at_us, t))
        return;
    memcpy(frame, buf, n);
    if (from(h->corrupt_at_us, t))
        frame[n - 1] ^= 0xFFu;
    if (from(h->delay_at_us, t) && h->n_held < sizeof h->held / sizeof h->held[0]) {
        h->held[h->n_held].due_us = host_micros(h) + h->delay_us;
        h->held[h->n_held].n = n;
        memcpy(h->held[h->n_held++].bytes, frame, n);
        return;
    }
    send_now(h, frame, n);
}

/* Send the delayed frames that are due (in order). */
static void release_held(host_ctx *h)
{
    while (h->n_held && (int32_t)(host_micros(h) - h->held[0].due_us) >= 0) {
        send_now(h, h->held[0].bytes, h->held[0].n);
        memmove(&h->held[0], &h->held[1], --h->n_held * sizeof h->held[0]);
    }
}

/* --inject KIND@TIME[=VALUE]: 0, or -1 for a malformed one. */
static int inject(host_ctx *h, const char *spec)
{
    static const char *const kinds[] = {"fault", "encoder", "glitch", "freeze", "drop", "corrupt", "delay"};
    char kind[16], *end;
    const char *at = strchr(spec, '@');
    double when, value = 0.0;
    size_t i;
    if (!at || (size_t)(at - spec) >= sizeof kind)
        return -1;
    memcpy(kind, spec, (size_t)(at - spec));
    kind[at - spec] = '\0';
    when = strtod(at + 1, &end);
    if (end == at + 1 || !(when >= 0.0 && when < 4000.0))
        return -1;
    if (*end == '=') {
        const char *v = end + 1;
        value = strtod(v, &end);
        if (end == v)
            return -1;
    }
    if (*end)
        return -1;
    for (i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        if (strcmp(kind, kinds[i]) == 0)
            break;
    switch (i) {
    case 0:
        return sim_hal_set(&h->sim, "fault_at", when);
    case 1:
        return sim_hal_set(&h->sim, "encoder_fault_at", when);
    case 2:
        return (value != 0.0 && sim_hal_set(&h->sim, "glitch", value)) || sim_hal_set(&h->sim, "glitch_at", when);
    case 3:
        return sim_hal_set(&h->sim, "freeze_at", when);
    case 4:
        h->drop_at_us = (int64_t)(when * 1e6);
        return 0;
    case 5:
        h->corrupt_at_us = (int64_t)(when * 1e6);
        return 0;
    case 6:
        if (!(value > 0.0 && value <= 1000.0))
            return -1;
        h->delay_at_us = (int64_t)(when * 1e6);
        h->delay_us = (uint32_t)(value * 1000.0);
        return 0;
    default:
        return -1;
    }
}

static void host_log(void *ctx, const rig_event *e)
{
    static const char *const names[] = {"command", "watchdog", "rig fault", "encoder fault",
                                        "open", "close", "expired", "rejected"};
    host_ctx *h = ctx;
    struct timespec ts;
    /* the host's CLOCK_MONOTONIC (s), of which the rig clock is the low 32 bits in microseconds */
    clock_gettime(CLOCK_MONOTONIC, &ts);
    if (h->log)
        fprintf(h->log, "%ld.%06ld,%s,%ld,%d,%d,%u\n", (long)ts.tv_sec, ts.tv_nsec / 1000L, names[e->kind],
                (long)e->seq, e->enabled, e->dac, e->status);
}

static int fail(const char *what, const char *detail)
{
    fprintf(stderr, "rig-sim: %s%s\n", what, detail);
    return 2;
}

static int open_udp(host_ctx *h, const char *spec, char *where, size_t room)
{
    struct sockaddr_in addr;
    socklen_t len = sizeof addr;
    char host[64];
    const char *colon = strrchr(spec, ':');
    char *end;
    long port;
    if (!colon || (size_t)(colon - spec) >= sizeof host)
        return -1;
    memcpy(host, spec, (size_t)(colon - spec));
    host[colon - spec] = '\0';
    port = strtol(colon + 1, &end, 10);
    if (*end || end == colon + 1 || port < 0 || port > 65535)
        return -1;
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, host, &addr.sin_addr) != 1)
        return -1;
    h->fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    if (h->fd < 0 || bind(h->fd, (struct sockaddr *)&addr, sizeof addr) != 0)
        return -1;
    getsockname(h->fd, (struct sockaddr *)&addr, &len);
    snprintf(where, room, "udp:%s:%u", host, (unsigned)ntohs(addr.sin_port));
    h->udp = 1;
    h->slave = -1;
    return 0;
}

static int open_pty(host_ctx *h, char *where, size_t room)
{
    struct termios raw;
    char name[256];
    if (openpty(&h->fd, &h->slave, name, NULL, NULL) != 0)
        return -1;
    tcgetattr(h->slave, &raw);
    cfmakeraw(&raw);
    tcsetattr(h->slave, TCSANOW, &raw);
    fcntl(h->fd, F_SETFL, fcntl(h->fd, F_GETFL) | O_NONBLOCK);
    snprintf(where, room, "serial:%s", name);
    h->udp = 0;
    return 0;
}

/* Real-time scheduling where permitted (as the Python emulator asks for); silently normal otherwise. */
static const char *realtime(void)
{
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = 60; /* above the master's 50: the simulated rig stands for hardware, which never waits */
    mlockall(MCL_CURRENT | MCL_FUTURE);
    return sched_setscheduler(0, SCHED_FIFO, &sp) == 0 ? "SCHED_FIFO 60" : "normal scheduling";
}

int main(int argc, char **argv)
{
    static host_ctx h;
    static rig_core rig;
    rig_hal hal = {host_micros, host_read_encoders, host_write_dac, host_motor_enable, host_rig_fault,
                   host_read, host_write, host_log, &h, 0};
    const char *udp = NULL, *log_path = NULL;
    int pty = 0, i;
    double duration = -1.0, watchdog_ms = RIG_WATCHDOG_MS;
    char where[300];
    uint32_t start;

    sim_hal_init(&h.sim);
    h.drop_at_us = h.corrupt_at_us = h.delay_at_us = -1;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end;
        if (strcmp(a, "--pty") == 0) {
            pty = 1;
        } else if (strcmp(a, "--udp") == 0 && v) {
            udp = v;
            i++;
        } else if (strcmp(a, "--log") == 0 && v) {
            log_path = v;
            i++;
        } else if ((strcmp(a, "--duration") == 0 || strcmp(a, "--watchdog-ms") == 0) && v) {
            double x = strtod(v, &end);
            if (*end || end == v || !(x > 0.0 && x < 1e6) || (a[2] == 'w' && !(x >= 6.0 && x <= 60000.0)))
                return fail(a, ": must be a number > 0 (--watchdog-ms: 6 .. 60000)");
            *(a[2] == 'd' ? &duration : &watchdog_ms) = x;
            i++;
        } else if (strcmp(a, "--inject") == 0 && v) {
            if (inject(&h, v) != 0)
                return fail("--inject: expected KIND@TIME[=VALUE] with KIND one of fault, encoder, glitch, freeze, "
                            "drop, corrupt, delay (delay=MS in 0 .. 1000), got ", v);
            i++;
        } else if (strcmp(a, "--set") == 0 && v) {
            char name[64];
            const char *eq = strchr(v, '=');
            double x;
            if (!eq || (size_t)(eq - v) >= sizeof name)
                return fail("--set: expected NAME=VALUE, got ", v);
            memcpy(name, v, (size_t)(eq - v));
            name[eq - v] = '\0';
            x = strtod(eq + 1, &end);
            if (*end || end == eq + 1 || sim_hal_set(&h.sim, name, x) != 0)
                return fail("--set: unknown parameter or value out of range: ", v);
            i++;
        } else {
            return fail("unknown or incomplete option ", a);
        }
    }
    if (pty == (udp != NULL))
        return fail("give one of --pty or --udp HOST:PORT", "");
    if (udp ? open_udp(&h, udp, where, sizeof where) : open_pty(&h, where, sizeof where))
        return fail(udp ? "cannot open UDP port " : "cannot open a pseudo-terminal", udp ? udp : "");
    if (log_path) {
        static char log_buffer[1 << 20]; /* few write calls: a write may stall on a busy disk */
        h.log = fopen(log_path, "w");
        if (!h.log)
            return fail("--log: cannot write ", log_path);
        setvbuf(h.log, log_buffer, _IOFBF, sizeof log_buffer);
        fputs("time,event,seq,enabled,dac,status\n", h.log);
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    hal.datagrams = h.udp;
    rig_init(&rig, &hal);
    rig.watchdog_ms = (uint16_t)watchdog_ms;
    printf("rig-sim: listening on %s (%s)\n", where, realtime());
    fflush(stdout);
    start = host_micros(NULL);
    while (running && (duration < 0 || host_micros(NULL) - start < (uint32_t)(duration * 1e6))) {
        fd_set fds;
        struct timeval tv = {0, 500}; /* poll at least every 0.5 ms: watchdog and 5 ms cycle */
        FD_ZERO(&fds);
        FD_SET(h.fd, &fds);
        if (select(h.fd + 1, &fds, NULL, NULL, &tv) < 0 && errno != EINTR)
            break;
        sim_hal_advance(&h.sim, host_micros(NULL));
        rig_poll(&rig);
        release_held(&h);
    }
    if (h.log)
        fclose(h.log);
    return 0;
}
