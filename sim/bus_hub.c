/*
 * bus_hub.c - I2C bus between simavr's TWI master and the slave parts (see bus_hub.h).
 *
 * simavr 1.6 facts this relies on (simavr/sim/avr_twi.c):
 * - the master raises TWI_IRQ_OUTPUT and reads the ACK state right after the raise returns,
 *   so every reply must be raised synchronously from inside the dispatch;
 * - a message on TWI_IRQ_INPUT with TWI_COND_ACK and data 0 clears an ACK already given, and
 *   one with TWI_COND_START resets the master: the hub only ever raises positive ACKs and
 *   READ data towards the master;
 * - _avr_twi_status_set() writes TWSR, then raises TWI_IRQ_STATUS, then the interrupt: the
 *   status hook can rewrite TWSR before the firmware sees it (fix 2, arbitration loss);
 * - TWINT has raise_sticky = 1 in cores/sim_megax8.h, so writing 1 never clears it (fix 1).
 */
#include "bus_hub.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_twi.h>
#include <simavr/sim_io.h>
#include <simavr/sim_time.h>

/* ATmega328P data-space addresses (HARDWARE.md 5.1, avr/iom328p.h) */
#define REG_PINC  0x26u
#define REG_DDRC  0x27u
#define REG_PORTC 0x28u
#define REG_TWSR  0xB9u
#define REG_TWCR  0xBCu
#define TWCR_TWINT 0x80u
#define TWCR_TWEN  0x04u
#define PIN_SDA   0x10u  /* PC4 */
#define PIN_SCL   0x20u  /* PC5 */

/* TWI master status codes (HARDWARE.md 5.2) */
#define TWS_MT_SLA_ACK   0x18u
#define TWS_MT_SLA_NACK  0x20u
#define TWS_MT_DATA_ACK  0x28u
#define TWS_MT_DATA_NACK 0x30u
#define TWS_ARB_LOST     0x38u

typedef struct hub_port {
    struct bus_hub *hub;
    char name[16];
    bool absent;
    avr_irq_t *irq;          /* [0] hub -> slave, [1] slave -> hub */
} hub_port_t;

struct bus_hub {
    struct avr_t *avr;
    avr_twi_t *twi;
    avr_irq_t *twi_in;
    avr_irq_t *sda_pin;
    hub_port_t ports[BUS_HUB_MAX_PORTS];
    int nports;

    /* replies collected during one dispatch */
    bool dispatching;
    bool reply_ack;
    bool reply_read;
    uint8_t read_data;

    /* current transfer */
    uint8_t cur_addr8;
    bool drop_transfer;      /* an absent address or injected NACK of the address byte */
    bool sla_w_pending;      /* the next status follows an SLA+W (fix 2) */
    bool arb_lost_pending;   /* the next status is an arbitration loss (SDA held) */
    uint32_t xfer_bytes;     /* data bytes (written or read) since the last START */
    bool ssd_guard;

    /* faults */
    bool addr_absent[128];
    uint8_t nack_addr7;
    uint32_t nack_countdown; /* 0 = off */
    bool sda_held;
    uint64_t hold_until_ns;
    int hold_clocks_left;    /* 0: stuck kind */
    bool scl_low;
    uint64_t released_ns;    /* the last SDA release, UINT64_MAX = never */
    bool released_by_clocks;
    bool storm_on;
    uint8_t storm_addr7;
    uint64_t storm_until_ns;
    double storm_p;
    uint32_t storm_bytes;    /* this storm's */
    uint32_t storm_nacks;
    uint8_t glitch_addr7;
    uint32_t glitch_k;       /* 0 = not armed */
    int glitch_hold;         /* 0: the slave lets go; k > 0 / -1: and holds SDA (clocks) */
    uint64_t glitch_fired_ns;

    /* the PINC read handler of the ioport module, wrapped */
    avr_io_read_t pinc_read_orig;
    void *pinc_read_param;

    uint32_t rng;
    bus_hub_stats_t stats;
    void (*trace)(void *ctx, const char *text);
    void *trace_ctx;
};

static void hub_trace(bus_hub_t *h, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void hub_trace(bus_hub_t *h, const char *fmt, ...)
{
    if (h->trace == NULL) {
        return;
    }
    char buf[160];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof(buf), fmt, ap);
    va_end(ap);
    h->trace(h->trace_ctx, buf);
}

static uint64_t hub_now_ns(const bus_hub_t *h)
{
    return h->avr != NULL ? avr_cycles_to_nsec(h->avr, h->avr->cycle) : 0;
}

static uint32_t hub_rand(bus_hub_t *h)
{
    /* xorshift32: deterministic per seed */
    uint32_t x = h->rng;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    h->rng = x;
    return x;
}

/* ------------------------------------------------------------------ towards the master */

static void hub_to_master(bus_hub_t *h, uint8_t msg, uint8_t data)
{
    if (h->twi_in != NULL) {
        avr_raise_irq(h->twi_in, avr_twi_irq_msg(msg, h->cur_addr8, data));
    }
}

static void hub_dispatch(bus_hub_t *h, uint32_t value)
{
    h->dispatching = true;
    h->reply_ack = false;
    h->reply_read = false;
    h->read_data = 0xFFu;
    for (int i = 0; i < h->nports; i++) {
        hub_port_t *p = &h->ports[i];
        if (!p->absent && p->irq != NULL) {
            avr_raise_irq(p->irq + 0, value);
        }
    }
    h->dispatching = false;
    if (h->reply_read) {
        hub_to_master(h, TWI_COND_READ, h->read_data);
    }
    if (h->reply_ack) {
        hub_to_master(h, TWI_COND_ACK, 1);
    }
}

/* deselect every slave, as a START to another address would */
static void hub_deselect_all(bus_hub_t *h)
{
    hub_dispatch(h, avr_twi_irq_msg(TWI_COND_STOP, h->cur_addr8, 1));
    h->reply_ack = false;
    h->reply_read = false;
}

/* An address byte or a written byte to @p addr7: NACKed by `nack <addr> <n>` or a storm? */
static bool hub_count_nack(bus_hub_t *h, uint8_t addr7)
{
    bool nack = false;
    if (h->nack_countdown != 0 && addr7 == h->nack_addr7) {
        h->nack_countdown--;
        if (h->nack_countdown == 0) {
            h->stats.injected_nacks++;
            hub_trace(h, "i2c: injected NACK to 0x%02x", addr7);
            nack = true;
        }
    }
    if (h->storm_on && addr7 == h->storm_addr7 && hub_now_ns(h) < h->storm_until_ns) {
        h->storm_bytes++;
        h->stats.storm_bytes++;
        /* 24 bits of the draw against p: p = 1 NACKs every byte */
        if ((double)(hub_rand(h) >> 8) < h->storm_p * 16777216.0) {
            h->storm_nacks++;
            h->stats.storm_nacks++;
            h->stats.injected_nacks++;
            nack = true;
        }
    }
    return nack;
}

static void hub_storm_end(bus_hub_t *h)
{
    if (h->storm_on) {
        h->storm_on = false;
        hub_trace(h, "i2c: NACK storm at 0x%02x over: %u of %u bytes NACKed", h->storm_addr7,
                  (unsigned)h->storm_nacks, (unsigned)h->storm_bytes);
    }
}

static void hub_master_msg_held(bus_hub_t *h, uint8_t msg, uint8_t addr8, uint8_t data);

/* The byte that has just come (the xfer_bytes-th of the transfer): the glitch's? */
static bool hub_glitch_due(const bus_hub_t *h)
{
    return h->glitch_k != 0 && !h->drop_transfer && (h->cur_addr8 >> 1) == h->glitch_addr7
           && h->xfer_bytes == h->glitch_k;
}

/* The slave loses the transfer at this byte, as if a glitch on SCL or SDA had been a STOP: it
 * hears nothing more of it (a written byte gets no ACK, a read byte and the rest of the burst
 * read as the pull-ups' ones); with a hold, it also stops mid-byte with SDA low. */
static void hub_glitch_fire(bus_hub_t *h, uint8_t msg, uint8_t addr8, uint8_t data)
{
    const uint32_t k = h->glitch_k;
    h->glitch_k = 0;
    h->glitch_fired_ns = hub_now_ns(h);
    h->stats.glitches++;
    hub_deselect_all(h);
    h->drop_transfer = true;
    const char *dir = (msg & TWI_COND_READ) ? "read" : "written";
    if (h->glitch_hold != 0) {
        hub_trace(h, "i2c: glitch at byte %u %s at 0x%02x: the slave holds SDA", (unsigned)k,
                  dir, h->glitch_addr7);
        (void)bus_hub_sda_hold(h, BUS_HUB_GLITCH_HOLD_NS, h->glitch_hold);
        hub_master_msg_held(h, msg, addr8, data);
        return;
    }
    hub_trace(h, "i2c: glitch at byte %u %s at 0x%02x: the slave lets go", (unsigned)k, dir,
              h->glitch_addr7);
    if (msg & TWI_COND_READ) {
        hub_to_master(h, TWI_COND_READ, 0xFFu);
    }
}

/* A master message while SDA is held low: nobody hears it; the master's own bits decide. */
static void hub_master_msg_held(bus_hub_t *h, uint8_t msg, uint8_t addr8, uint8_t data)
{
    if (msg & TWI_COND_START) {
        /* address bits go out MSB first: the first 1 meets the low line */
        if (addr8 != 0) {
            h->arb_lost_pending = true;
        } else {
            hub_to_master(h, TWI_COND_ACK, 1);
        }
    } else if (msg & TWI_COND_WRITE) {
        if (data != 0) {
            h->arb_lost_pending = true;
        } else {
            hub_to_master(h, TWI_COND_ACK, 1);  /* ACK slot reads low */
        }
    } else if (msg & TWI_COND_READ) {
        hub_to_master(h, TWI_COND_READ, 0x00);
        if (!(msg & TWI_COND_ACK)) {
            h->arb_lost_pending = true;  /* a NACK (SDA released) reads back low */
        }
    }
}

static void hub_master_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    bus_hub_t *h = param;
    avr_twi_msg_irq_t m;
    m.u.v = value;
    uint8_t msg = m.u.twi.msg;
    uint8_t addr8 = m.u.twi.addr;
    uint8_t data = m.u.twi.data;

    if (msg & TWI_COND_START) {
        h->stats.starts++;
        h->cur_addr8 = addr8;
        h->xfer_bytes = 0;
        h->drop_transfer = false;
        h->sla_w_pending = !(addr8 & 1u);
        h->arb_lost_pending = false;
        if (h->sda_held) {
            h->drop_transfer = true;
            hub_master_msg_held(h, msg, addr8, data);
            return;
        }
        uint8_t addr7 = addr8 >> 1;
        bool nack = hub_count_nack(h, addr7);
        if (h->addr_absent[addr7] || nack) {
            h->drop_transfer = true;
            hub_deselect_all(h);
            return;
        }
        hub_dispatch(h, value);
        if (h->reply_ack) {
            h->stats.acked_starts++;
        }
        return;
    }
    if (msg & TWI_COND_STOP) {
        h->stats.stops++;
        h->drop_transfer = false;
        if (!h->sda_held) {
            hub_dispatch(h, value);
        }
        return;
    }
    if (h->sda_held) {
        hub_master_msg_held(h, msg, addr8, data);
        return;
    }
    if (msg & TWI_COND_WRITE) {
        h->stats.bytes_written++;
        uint8_t addr7 = (uint8_t)(h->cur_addr8 >> 1);
        bool first = h->xfer_bytes++ == 0;
        if (hub_glitch_due(h)) {
            hub_glitch_fire(h, msg, addr8, data);
            return;
        }
        if (h->drop_transfer || hub_count_nack(h, addr7)) {
            return;  /* unheard: NACK */
        }
        if (h->ssd_guard && first && (addr7 & 0x7Eu) == 0x3Cu && (data & (uint8_t)~0x40u) != 0) {
            h->stats.ssd1306_refused++;
            hub_trace(h, "i2c: SSD1306 control byte 0x%02x refused (simavr's part would abort)",
                      data);
            return;
        }
        hub_dispatch(h, value);
        return;
    }
    if (msg & TWI_COND_READ) {
        h->stats.bytes_read++;
        h->xfer_bytes++;
        if (hub_glitch_due(h)) {
            hub_glitch_fire(h, msg, addr8, data);
            return;
        }
        if (h->drop_transfer) {
            hub_to_master(h, TWI_COND_READ, 0xFFu);  /* released bus reads ones */
            return;
        }
        hub_dispatch(h, value);
        return;
    }
}

static void hub_slave_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    hub_port_t *p = param;
    bus_hub_t *h = p->hub;
    if (p->absent) {
        return;
    }
    avr_twi_msg_irq_t m;
    m.u.v = value;
    uint8_t msg = m.u.twi.msg;
    if (h->dispatching) {
        if ((msg & TWI_COND_ACK) && (m.u.twi.data & 1u)) {
            h->reply_ack = true;
        }
        if (msg & TWI_COND_READ) {
            h->reply_read = true;
            h->read_data &= m.u.twi.data;
        }
        return;
    }
    /* outside a dispatch (should not happen: no clock stretching): pass on what is safe */
    if (h->sda_held || (msg & TWI_COND_START)) {
        return;
    }
    if (msg & TWI_COND_READ) {
        hub_to_master(h, TWI_COND_READ, m.u.twi.data);
    }
    if ((msg & TWI_COND_ACK) && (m.u.twi.data & 1u)) {
        hub_to_master(h, TWI_COND_ACK, 1);
    }
}

static void hub_status_notify(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    bus_hub_t *h = param;
    struct avr_t *avr = h->avr;
    uint8_t st = (uint8_t)(value & 0xF8u);
    if (h->arb_lost_pending) {
        h->arb_lost_pending = false;
        h->sla_w_pending = false;
        avr->data[REG_TWSR] = (uint8_t)((avr->data[REG_TWSR] & 0x07u) | TWS_ARB_LOST);
        if (h->twi != NULL) {
            /* lost arbitration: the TWI falls back to not-addressed slave mode */
            h->twi->state = 0;
            h->twi->peer_addr = 0;
        }
        h->stats.arbitration_lost++;
        return;
    }
    if (h->sla_w_pending) {
        h->sla_w_pending = false;
        uint8_t fixed = st;
        if (st == TWS_MT_DATA_ACK) {
            fixed = TWS_MT_SLA_ACK;
        } else if (st == TWS_MT_DATA_NACK) {
            fixed = TWS_MT_SLA_NACK;
        }
        if (fixed != st) {
            avr->data[REG_TWSR] = (uint8_t)((avr->data[REG_TWSR] & 0x07u) | fixed);
            h->stats.slaw_fixed++;
        }
    }
}

/* Fix 1: writing a one to TWINT clears it (runs after avr_twi_write through the io mux). */
static void hub_twcr_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    bus_hub_t *h = param;
    if (v & TWCR_TWINT) {
        avr->data[addr] &= (uint8_t)~TWCR_TWINT;
    }
    if (!(avr->data[REG_TWCR] & TWCR_TWEN)) {
        h->sla_w_pending = false;
        h->arb_lost_pending = false;
    }
}

/* ------------------------------------------------------------------ SDA / SCL as pins */

static void hub_sda_release(bus_hub_t *h, const char *why, bool by_clocks)
{
    if (!h->sda_held) {
        return;
    }
    h->sda_held = false;
    h->hold_clocks_left = 0;
    h->released_ns = hub_now_ns(h);
    h->released_by_clocks = by_clocks;
    if (h->sda_pin != NULL) {
        avr_raise_irq(h->sda_pin, 1);
    }
    hub_trace(h, "i2c: SDA released (%s)", why);
}

static void hub_scl_update(bus_hub_t *h)
{
    struct avr_t *avr = h->avr;
    bool twen = (avr->data[REG_TWCR] & TWCR_TWEN) != 0;
    bool low = !twen && (avr->data[REG_DDRC] & PIN_SCL) && !(avr->data[REG_PORTC] & PIN_SCL);
    if (h->scl_low && !low) {
        h->stats.scl_clocks++;
        if (h->sda_held && h->hold_clocks_left > 0) {
            h->hold_clocks_left--;
            if (h->hold_clocks_left == 0) {
                hub_sda_release(h, "clocked out by SCL", true);
            }
        }
    }
    h->scl_low = low;
}

static void hub_portc_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)avr;
    (void)addr;
    (void)v;
    hub_scl_update(param);
}

/* PINC read: open-drain lines with pull-ups; SDA low while held. */
static uint8_t hub_pinc_read(struct avr_t *avr, avr_io_addr_t addr, void *param)
{
    bus_hub_t *h = param;
    uint8_t v = h->pinc_read_orig != NULL ? h->pinc_read_orig(avr, addr, h->pinc_read_param)
                                          : avr->data[addr];
    bool twen = (avr->data[REG_TWCR] & TWCR_TWEN) != 0;
    uint8_t ddr = avr->data[REG_DDRC];
    if (h->sda_held) {
        v &= (uint8_t)~PIN_SDA;
    } else if (twen || !(ddr & PIN_SDA)) {
        v |= PIN_SDA;
    }
    if (twen || !(ddr & PIN_SCL)) {
        v |= PIN_SCL;
    }
    avr->data[addr] = v;
    return v;
}

/* ------------------------------------------------------------------ public */

bus_hub_t *bus_hub_new(uint32_t seed)
{
    bus_hub_t *h = calloc(1, sizeof(*h));
    if (h == NULL) {
        return NULL;
    }
    h->rng = seed != 0 ? seed : 0x9E3779B9u;
    h->released_ns = UINT64_MAX;
    h->glitch_fired_ns = UINT64_MAX;
    return h;
}

void bus_hub_free(bus_hub_t *h)
{
    free(h);
}

int bus_hub_port_add(bus_hub_t *h, const char *name)
{
    if (h->nports >= BUS_HUB_MAX_PORTS) {
        return -1;
    }
    hub_port_t *p = &h->ports[h->nports];
    memset(p, 0, sizeof(*p));
    p->hub = h;
    snprintf(p->name, sizeof(p->name), "%s", name);
    return h->nports++;
}

int bus_hub_port_find(const bus_hub_t *h, const char *name)
{
    for (int i = 0; i < h->nports; i++) {
        if (strcmp(h->ports[i].name, name) == 0) {
            return i;
        }
    }
    return -1;
}

static avr_twi_t *hub_find_twi(struct avr_t *avr)
{
    for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
        if (io->kind != NULL && strcmp(io->kind, "twi") == 0) {
            return (avr_twi_t *)io;
        }
    }
    return NULL;
}

void bus_hub_connect(bus_hub_t *h, struct avr_t *avr)
{
    h->avr = avr;
    h->twi = hub_find_twi(avr);
    h->twi_in = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                            hub_master_notify, h);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_STATUS),
                            hub_status_notify, h);
    avr_register_io_write(avr, REG_TWCR, hub_twcr_write, h);
    avr_register_io_write(avr, REG_DDRC, hub_portc_write, h);
    avr_register_io_write(avr, REG_PORTC, hub_portc_write, h);

    /* wrap the ioport's PINC read handler (simavr refuses a second read handler) */
    avr_io_addr_t a = AVR_DATA_TO_IO(REG_PINC);
    h->pinc_read_orig = avr->io[a].r.c;
    h->pinc_read_param = avr->io[a].r.param;
    avr->io[a].r.c = hub_pinc_read;
    avr->io[a].r.param = h;

    h->sda_pin = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), 4);

    for (int i = 0; i < h->nports; i++) {
        hub_port_t *p = &h->ports[i];
        char n0[40];
        char n1[40];
        snprintf(n0, sizeof(n0), "32>hub.%s.out", p->name);
        snprintf(n1, sizeof(n1), "32<hub.%s.in", p->name);
        const char *names[2] = { n0, n1 };
        p->irq = avr_alloc_irq(&avr->irq_pool, 0, 2, names);
        avr_irq_register_notify(p->irq + 1, hub_slave_notify, p);
    }
    bus_hub_mcu_reset(h);
}

avr_irq_t *bus_hub_port_to_slave(bus_hub_t *h, int port)
{
    return port >= 0 && port < h->nports ? h->ports[port].irq + 0 : NULL;
}

avr_irq_t *bus_hub_port_from_slave(bus_hub_t *h, int port)
{
    return port >= 0 && port < h->nports ? h->ports[port].irq + 1 : NULL;
}

void bus_hub_mcu_reset(bus_hub_t *h)
{
    h->drop_transfer = false;
    h->sla_w_pending = false;
    h->arb_lost_pending = false;
    h->scl_low = false;
    if (h->avr != NULL) {
        /* simavr zeroes PINC on reset; the read wrapper restores the line levels */
        uint8_t *pinc = &h->avr->data[REG_PINC];
        *pinc = (uint8_t)(*pinc | PIN_SCL);
        *pinc = h->sda_held ? (uint8_t)(*pinc & ~PIN_SDA) : (uint8_t)(*pinc | PIN_SDA);
    }
}

void bus_hub_power_cycle(bus_hub_t *h)
{
    if (h->sda_held) {
        h->sda_held = false;
        h->hold_clocks_left = 0;
        h->released_ns = hub_now_ns(h);
        h->released_by_clocks = false;
        hub_trace(h, "i2c: SDA released (power cycle)");
    }
}

void bus_hub_set_port_absent(bus_hub_t *h, int port, bool absent)
{
    if (port < 0 || port >= h->nports) {
        return;
    }
    hub_port_t *p = &h->ports[port];
    const bool back = p->absent && !absent;
    p->absent = absent;
    if (back && p->irq != NULL) {
        /* a STOP to this device alone; its replies (none expected) are dropped */
        h->dispatching = true;
        avr_raise_irq(p->irq + 0, avr_twi_irq_msg(TWI_COND_STOP, h->cur_addr8, 1));
        h->dispatching = false;
        h->reply_ack = false;
        h->reply_read = false;
    }
}

bool bus_hub_port_is_absent(const bus_hub_t *h, int port)
{
    return port >= 0 && port < h->nports && h->ports[port].absent;
}

void bus_hub_set_addr_absent(bus_hub_t *h, uint8_t addr7, bool absent)
{
    h->addr_absent[addr7 & 0x7Fu] = absent;
}

void bus_hub_nack_nth(bus_hub_t *h, uint8_t addr7, uint32_t n)
{
    h->nack_addr7 = addr7 & 0x7Fu;
    h->nack_countdown = n;
}

void bus_hub_nack_storm(bus_hub_t *h, uint8_t addr7, uint64_t dur_ns, double p)
{
    hub_storm_end(h);
    if (dur_ns == 0) {
        return;
    }
    h->storm_on = true;
    h->storm_addr7 = addr7 & 0x7Fu;
    h->storm_until_ns = hub_now_ns(h) + dur_ns;
    h->storm_p = p;
    h->storm_bytes = 0;
    h->storm_nacks = 0;
    hub_trace(h, "i2c: NACK storm at 0x%02x for %.3f s, p=%.3f", h->storm_addr7,
              (double)dur_ns / 1e9, p);
}

void bus_hub_glitch(bus_hub_t *h, uint8_t addr7, uint32_t k, int hold_clocks)
{
    h->glitch_addr7 = addr7 & 0x7Fu;
    h->glitch_k = k;
    h->glitch_hold = hold_clocks;
    h->glitch_fired_ns = UINT64_MAX;
}

uint64_t bus_hub_glitch_fired_ns(const bus_hub_t *h)
{
    return h->glitch_fired_ns;
}

uint64_t bus_hub_sda_released_ns(const bus_hub_t *h, bool *by_clocks)
{
    if (by_clocks != NULL) {
        *by_clocks = h->released_by_clocks;
    }
    return h->released_ns;
}

int bus_hub_sda_hold(bus_hub_t *h, uint64_t dur_ns, int clocks)
{
    if (clocks < 0) {
        clocks = (int)(1u + hub_rand(h) % 9u);
    }
    h->sda_held = true;
    h->hold_clocks_left = clocks;
    uint64_t now = hub_now_ns(h);
    h->hold_until_ns = dur_ns == UINT64_MAX ? UINT64_MAX : now + dur_ns;
    if (h->sda_pin != NULL) {
        avr_raise_irq(h->sda_pin, 0);
    }
    if (clocks > 0) {
        hub_trace(h, "i2c: SDA held low (slave mid-byte, %d clocks)", clocks);
    } else {
        hub_trace(h, "i2c: SDA held low (stuck)");
    }
    return clocks;
}

void bus_hub_set_ssd1306_guard(bus_hub_t *h, bool on)
{
    h->ssd_guard = on;
}

bool bus_hub_sda_is_held(const bus_hub_t *h)
{
    return h->sda_held;
}

void bus_hub_poll(bus_hub_t *h)
{
    const uint64_t now = hub_now_ns(h);
    if (h->sda_held && now >= h->hold_until_ns) {
        hub_sda_release(h, "time out", false);
    }
    if (h->storm_on && now >= h->storm_until_ns) {
        hub_storm_end(h);
    }
}

uint64_t bus_hub_next_event_ns(const bus_hub_t *h)
{
    uint64_t t = h->sda_held ? h->hold_until_ns : UINT64_MAX;
    if (h->storm_on && h->storm_until_ns < t) {
        t = h->storm_until_ns;
    }
    return t;
}

const bus_hub_stats_t *bus_hub_stats(const bus_hub_t *h)
{
    return &h->stats;
}

void bus_hub_set_trace(bus_hub_t *h, void (*trace)(void *ctx, const char *text), void *ctx)
{
    h->trace = trace;
    h->trace_ctx = ctx;
}
