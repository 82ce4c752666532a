/**
 * @file mpu9250_part.c
 * @brief simavr glue for the MPU-9250 model: TWI messages in and out, INT on PD2, a cycle
 * timer that runs the model's sample clock between bus events.
 *
 * simavr 1.6 TWI protocol (avr_twi.c, SIMAVR.md): the master raises on TWI_IRQ_OUTPUT
 *   START  with the SLA+R/W byte in addr (one message per START or repeated START),
 *   WRITE  with the data byte, READ (with ACK when the master will ACK), STOP.
 * A slave ACKs by raising TWI_COND_ACK with data 1 on TWI_IRQ_INPUT, answers a READ with
 * TWI_COND_READ and the byte, and otherwise stays silent (a NACK is the absence of an ACK).
 */
#include "mpu9250_part.h"

#include <string.h>

#include <simavr/avr_ioport.h>
#include <simavr/avr_twi.h>
#include <simavr/sim_cycle_timers.h>

enum {
    PART_IRQ_TWI_IN = 0,   /* messages from the master */
    PART_IRQ_TWI_OUT,      /* our replies */
    PART_IRQ_COUNT
};

static const char *k_irq_names[PART_IRQ_COUNT] = {
    [PART_IRQ_TWI_IN] = "32<mpu9250.twi.in",
    [PART_IRQ_TWI_OUT] = "8>mpu9250.twi.out",
};

uint64_t mpu9250_part_time_ns(const struct avr_t *avr)
{
    uint64_t f = avr->frequency != 0u ? avr->frequency : 1u;
    uint64_t c = avr->cycle;
    /* split to keep cycle * 1e9 from overflowing on long runs */
    return (c / f) * 1000000000ull + ((c % f) * 1000000000ull) / f;
}

/** First cycle whose time is >= @p t_ns. */
static avr_cycle_count_t part_cycle_at(const struct avr_t *avr, uint64_t t_ns)
{
    uint64_t f = avr->frequency != 0u ? avr->frequency : 1u;
    uint64_t whole = t_ns / 1000000000ull;
    uint64_t frac = t_ns % 1000000000ull;
    return whole * f + (frac * f + 999999999ull) / 1000000000ull;
}

static void part_update_pin(mpu9250_part_t *p)
{
    bool level = mpu_model_int_level(p->model);
    if (p->int_pin != NULL && level != p->int_level) {
        avr_raise_irq(p->int_pin, level ? 1u : 0u);
    }
    p->int_level = level;
}

/** Absolute cycle of the model's next event, 0 if none. */
static avr_cycle_count_t part_next_cycle(const mpu9250_part_t *p)
{
    uint64_t t = mpu_model_next_event_ns(p->model);
    avr_cycle_count_t c;
    if (t == UINT64_MAX) {
        return 0;
    }
    c = part_cycle_at(p->avr, t);
    if (c <= p->avr->cycle) {
        c = p->avr->cycle + 1u;
    }
    return c;
}

static avr_cycle_count_t part_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    mpu9250_part_t *p = (mpu9250_part_t *)param;
    (void)when;
    mpu_model_advance(p->model, mpu9250_part_time_ns(avr));
    part_update_pin(p);
    return part_next_cycle(p);  /* simavr reschedules on a non-zero absolute cycle */
}

static void part_reschedule(mpu9250_part_t *p)
{
    avr_cycle_count_t c = part_next_cycle(p);
    if (c == 0u) {
        avr_cycle_timer_cancel(p->avr, part_timer, p);
    } else {
        avr_cycle_timer_register(p->avr, c - p->avr->cycle, part_timer, p);
    }
}

static void part_reply(mpu9250_part_t *p, uint8_t cond, uint8_t addr, uint8_t data)
{
    avr_raise_irq(p->irq + PART_IRQ_TWI_OUT, avr_twi_irq_msg(cond, addr, data));
}

static void part_twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    mpu9250_part_t *p = (mpu9250_part_t *)param;
    avr_twi_msg_irq_t v;
    uint64_t now = mpu9250_part_time_ns(p->avr);
    (void)irq;

    v.u.v = value;
    mpu_model_advance(p->model, now);

    if ((v.u.twi.msg & TWI_COND_STOP) != 0u) {
        p->selected = false;
        mpu_model_i2c_stop(p->model, now);
    }
    if ((v.u.twi.msg & TWI_COND_START) != 0u) {
        uint8_t addr8 = v.u.twi.addr;
        p->selected = mpu_model_i2c_start(p->model, (uint8_t)(addr8 >> 1), (addr8 & 1u) != 0u,
                                          now);
        if (p->selected) {
            part_reply(p, TWI_COND_ACK, addr8, 1u);
        }
    } else if (p->selected) {
        if ((v.u.twi.msg & TWI_COND_WRITE) != 0u) {
            if (mpu_model_i2c_write(p->model, v.u.twi.data, now)) {
                part_reply(p, TWI_COND_ACK, v.u.twi.addr, 1u);
            }
        } else if ((v.u.twi.msg & TWI_COND_READ) != 0u) {
            part_reply(p, TWI_COND_READ, v.u.twi.addr, mpu_model_i2c_read(p->model, now));
        }
    }

    part_update_pin(p);
    part_reschedule(p);
}

void mpu9250_part_sync(mpu9250_part_t *p)
{
    p->selected = false;
    part_update_pin(p);
    part_reschedule(p);
}

void mpu9250_part_init(struct avr_t *avr, mpu9250_part_t *p, mpu_model_t *model)
{
    memset(p, 0, sizeof *p);
    p->avr = avr;
    p->model = model;
    p->irq = avr_alloc_irq(&avr->irq_pool, 0, PART_IRQ_COUNT, k_irq_names);
    avr_irq_register_notify(p->irq + PART_IRQ_TWI_IN, part_twi_hook, p);
    p->int_level = mpu_model_int_level(model);
}

void mpu9250_part_attach(mpu9250_part_t *p, avr_irq_t *bus_out, avr_irq_t *bus_in,
                         bool int_wired)
{
    struct avr_t *avr = p->avr;
    if (bus_out == NULL) {
        bus_out = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT);
    }
    if (bus_in == NULL) {
        bus_in = avr_io_getirq(avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    }
    avr_connect_irq(bus_out, p->irq + PART_IRQ_TWI_IN);
    avr_connect_irq(p->irq + PART_IRQ_TWI_OUT, bus_in);
    p->int_pin = int_wired ? avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2) : NULL;

    mpu_model_advance(p->model, mpu9250_part_time_ns(avr));
    p->int_level = mpu_model_int_level(p->model);
    if (p->int_pin != NULL) {
        avr_raise_irq(p->int_pin, p->int_level ? 1u : 0u);
    }
    part_reschedule(p);
}
