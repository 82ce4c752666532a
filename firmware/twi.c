/**
 * @file twi.c
 * @brief Interrupt-driven TWI master (ATmega328P DS "2-wire Serial Interface", HARDWARE.md 5).
 *
 * The transfer runs as a state machine in TWI_vect. Each phase accepts only the status codes the
 * datasheet lists for it (DS Tables "Status codes for Master Transmitter Mode" and "... Master
 * Receiver Mode", HARDWARE.md 5.2); anything else ends the transfer with STATUS_BUS. Every end,
 * good or bad, writes TWSTO|TWINT: a STOP on the bus after success or NACK, and for arbitration
 * lost (0x38) or bus error (0x00) the datasheet's "release the lines, no STOP sent" action.
 *
 * Interrupt-driven rather than polled because simavr 1.6 never clears TWINT when 1 is written to
 * it (SIMAVR.md, TWI bug 1), while each new status still raises a fresh interrupt.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/delay.h>

#include "twi.h"

/* DS "Bit Rate Generator Unit": SCL = F_CPU / (16 + 2 * TWBR * 4^TWPS); 16 MHz, TWBR = 12,
 * TWPS = 0 -> 400 kHz (HARDWARE.md 5.1). */
#define TWI_TWBR_400KHZ 12u

/* TWSR[7:3] is the status, TWSR[1:0] the prescaler (HARDWARE.md 5.1). */
#define TWI_STATUS_MASK 0xF8u

/* Master status codes (HARDWARE.md 5.2). */
#define TWI_ST_BUS_ERROR   0x00u
#define TWI_ST_START       0x08u
#define TWI_ST_RESTART     0x10u
#define TWI_ST_MT_SLA_ACK  0x18u
#define TWI_ST_MT_SLA_NACK 0x20u
#define TWI_ST_MT_DATA_ACK 0x28u
#define TWI_ST_MT_DATA_NACK 0x30u
#define TWI_ST_ARB_LOST    0x38u
#define TWI_ST_MR_SLA_ACK  0x40u
#define TWI_ST_MR_SLA_NACK 0x48u
#define TWI_ST_MR_DATA_ACK 0x50u
#define TWI_ST_MR_DATA_NACK 0x58u

/* TWCR values. TWIE stays set while the TWI is enabled so that a bus error seen while idle is
 * also released by the ISR instead of leaving TWINT set. */
#define TWI_CR_IDLE  ((uint8_t)(_BV(TWEN) | _BV(TWIE)))
#define TWI_CR_GO    ((uint8_t)(TWI_CR_IDLE | _BV(TWINT)))
#define TWI_CR_ACK   ((uint8_t)(TWI_CR_GO | _BV(TWEA)))
#define TWI_CR_START ((uint8_t)(TWI_CR_GO | _BV(TWSTA)))
#define TWI_CR_STOP  ((uint8_t)(TWI_CR_GO | _BV(TWSTO)))

/* Wait bound: one byte is 9 SCL periods = 9 * (16 + 2 * 12) = 360 CPU cycles = 22.5 us at
 * 400 kHz. Allow 4x that per byte (slow slaves, clock stretching, START/STOP set-up) plus a
 * fixed 1 ms. Longest transfer: 255 + 255 data bytes + 2 address bytes -> 47.1 ms. */
#define TWI_WAIT_US_PER_BYTE 90u
#define TWI_WAIT_MARGIN_US   1000u
#define TWI_WAIT_STEP_US     2u

/* After TWSTO the TWI clears it once the STOP is on the bus (DS TWCR description): a few us at
 * 400 kHz. It can only stay set if a slave holds SCL low. */
#define TWI_STOP_WAIT_US 100u

/* Bus clear (UM10204 3.1.16, HARDWARE.md 5.3): up to 9 clocks at <= 100 kHz. */
#define TWI_RECOVER_CLOCKS  9u
#define TWI_RECOVER_HALF_US 5u

#define TWI_SDA_BIT PINC4
#define TWI_SCL_BIT PINC5

/* A phase is the status code it expects (TWSR[7:3]) plus flags in bits 2..0, which TWSR's
 * status never has: TWI_PH_NACK_OK marks the phases whose NACK code (expected + 8) is legal. */
#define TWI_PH_NACK_OK 0x01u

enum {
    TWI_PH_IDLE = 0,
    TWI_PH_START = TWI_ST_START,                          /**< START requested, expect 0x08 */
    TWI_PH_RESTART = TWI_ST_RESTART,                      /**< repeated START, expect 0x10 */
    TWI_PH_SLA_W = TWI_ST_MT_SLA_ACK | TWI_PH_NACK_OK,    /**< SLA+W sent, 0x18 / 0x20 */
    TWI_PH_WRITE = TWI_ST_MT_DATA_ACK | TWI_PH_NACK_OK,   /**< data byte sent, 0x28 / 0x30 */
    TWI_PH_SLA_R = TWI_ST_MR_SLA_ACK | TWI_PH_NACK_OK,    /**< SLA+R sent, 0x40 / 0x48 */
    TWI_PH_READ = TWI_ST_MR_DATA_ACK,     /**< byte requested with ACK (more follow), 0x50 */
    TWI_PH_READ_LAST = TWI_ST_MR_DATA_NACK /**< last byte requested with NACK, 0x58 */
};

typedef struct {
    const uint8_t *wdata;
    uint8_t *rdata;
    uint8_t sla_w;     /**< address << 1, R/W bit 0 */
    uint8_t wlen;
    uint8_t rlen;
    uint8_t idx;       /**< bytes done in the current phase (write, then read) */
    uint8_t phase;     /**< TWI_PH_*; TWI_PH_IDLE = not busy */
    status_t result;
} twi_state_t;

static volatile twi_state_t s_twi;

/* The state through a pointer gcc cannot fold back into the address: fields are then reached
 * with a displacement (2 bytes) instead of a 16-bit address (4 bytes). */
#define TWI_STATE_PTR(t)                                      \
    __asm__("" : "=b"(t) : "0"(&s_twi))

/** Called with the ISR or with interrupts off only: ends the transfer. */
static inline __attribute__((always_inline)) void twi_finish(twi_state_t *t, status_t result)
{
    t->result = result;
    t->phase = TWI_PH_IDLE;
}

/** TWI pins as plain inputs without pull-ups: they pull to 5 V, the bus is pulled up to 3.3 V
 *  (HARDWARE.md 5.4). One bit per statement so each is a single atomic cbi. */
static inline __attribute__((always_inline)) void twi_pins_release(void)
{
    PORTC &= (uint8_t)~_BV(PORTC4);
    PORTC &= (uint8_t)~_BV(PORTC5);
    DDRC &= (uint8_t)~_BV(DDC4);
    DDRC &= (uint8_t)~_BV(DDC5);
}

void twi_init(void)
{
    PRR &= (uint8_t)~_BV(PRTWI);
    twi_pins_release();

    TWCR = 0u;
    TWSR = 0u;  /* TWPS = 0: prescaler 1 */
    TWBR = TWI_TWBR_400KHZ;
    s_twi.phase = TWI_PH_IDLE;
    s_twi.result = STATUS_OK;
    TWCR = TWI_CR_IDLE;
}

/** TWEN = 0 releases SDA and SCL at once (twi_init() writes TWCR = 0 after the pins' port
 *  bits, which the TWI overrides while it is enabled); then a fresh TWI, idle, and the transfer
 *  ended with @p result (a stuck bus or a time-out). */
static NOINLINE status_t twi_abort(status_t result)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        twi_init();
        s_twi.result = result;
    }
    return result;
}

status_t twi_start(uint8_t addr, const uint8_t *wdata, uint8_t wlen, uint8_t *rdata,
                   uint8_t rlen)
{
    /* (no argument checks: every caller passes a 7-bit address and at least one length, with
     * its buffer) */
    volatile twi_state_t *t;
    TWI_STATE_PTR(t);
    if (t->phase != TWI_PH_IDLE) {
        return STATUS_BUSY;
    }

    /* The previous STOP must be on the bus before the next START is requested. */
    uint8_t wait_us = TWI_STOP_WAIT_US;
    while ((TWCR & _BV(TWSTO)) != 0u) {
        if (wait_us == 0u) {
            /* SCL held low by a slave: reset the TWI and report a stuck bus. */
            return twi_abort(STATUS_BUS);
        }
        --wait_us;
        _delay_us(1);
    }

    t->wdata = wdata;
    t->rdata = rdata;
    t->sla_w = (uint8_t)(addr << 1);
    t->wlen = wlen;
    t->rlen = rlen;
    t->idx = 0u;
    t->result = STATUS_OK;
    t->phase = TWI_PH_START;
    TWCR = TWI_CR_START;
    return STATUS_OK;
}

bool twi_is_busy(void)
{
    return s_twi.phase != TWI_PH_IDLE;
}

status_t twi_result(void)
{
    return s_twi.result;
}

status_t twi_wait(void)
{
    /* A cycle-counted loop rather than timebase_us(): it ends even with Timer0 stopped or
     * interrupts off. Interrupts can only make each step longer, never shorten the bound. */
    /* (bytes * TWI_WAIT_US_PER_BYTE + TWI_WAIT_MARGIN_US) / TWI_WAIT_STEP_US, both terms even;
     * the bytes of both directions and two address bytes (SLA+W, SLA+R: a transfer in one
     * direction has only one, and its bound one byte time more) */
    const uint16_t bytes = (uint16_t)((uint16_t)s_twi.wlen + s_twi.rlen + 2u);
    uint16_t steps = (uint16_t)(TWI_WAIT_MARGIN_US / TWI_WAIT_STEP_US +
                                bytes * (TWI_WAIT_US_PER_BYTE / TWI_WAIT_STEP_US));

    while (s_twi.phase != TWI_PH_IDLE) {
        if (steps == 0u) {
            /* Re-check with interrupts off: the ISR may have finished just now. */
            const uint8_t sreg = SREG;
            cli();
            if (s_twi.phase != TWI_PH_IDLE) {
                (void)twi_abort(STATUS_TIMEOUT);
            }
            SREG = sreg;
            break;
        }
        --steps;
        _delay_us(TWI_WAIT_STEP_US);
    }
    return s_twi.result;
}

status_t twi_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                      uint8_t *rdata, uint8_t rlen)
{
    (void)ctx;
    status_t st = twi_start(addr, wdata, wlen, rdata, rlen);
    if (st != STATUS_OK) {
        return st;
    }
    return twi_wait();
}

/* Half a bus-clear clock, out of line: five copies of the delay loop cost more than the calls,
 * which only make each half period a few cycles longer (the clock slower: still <= 100 kHz). */
static NOINLINE void twi_recover_half(void)
{
    _delay_us(TWI_RECOVER_HALF_US);
}

status_t twi_recover(void)
{
    /* TWEN = 0 hands PC4/PC5 back to the port (DS "Overview of the TWI Module"). Open drain by
     * DDR only: DDR = 1 drives low, DDR = 0 releases; PORT stays 0 so a line is never driven
     * high into the 3.3 V bus (HARDWARE.md 5.3). TWIE goes with TWEN: no TWI interrupt until
     * twi_init() below, which also leaves the state idle. */
    TWCR = 0u;
    twi_pins_release();
    twi_recover_half();

    /* A slave stopped in mid-byte holds SDA low; clock it out (UM10204 3.1.16). */
    for (uint8_t i = 0u; (i < TWI_RECOVER_CLOCKS) && ((PINC & _BV(TWI_SDA_BIT)) == 0u); ++i) {
        DDRC |= _BV(DDC5);
        twi_recover_half();
        DDRC &= (uint8_t)~_BV(DDC5);
        twi_recover_half();
    }

    /* STOP with SCL still released (high): SDA low (seen as a START, which resets every
     * slave's bit counter), then SDA released (the STOP). Not lowering SCL first avoids a
     * tenth clock during which a slave-transmitter could drive its next bit and mask the STOP. */
    DDRC |= _BV(DDC4);
    twi_recover_half();
    DDRC &= (uint8_t)~_BV(DDC4);
    twi_recover_half();

    const bool sda_high = (PINC & _BV(TWI_SDA_BIT)) != 0u;
    twi_init();
    return sda_high ? STATUS_OK : STATUS_BUS;
}

/*
 * Datasheet-strict state machine: each phase accepts only its own status codes. The phase
 * holds the one code that moves it on (its ACK code); the phases marked TWI_PH_NACK_OK also
 * accept the NACK code 8 above it, which ends the transfer with STATUS_NACK. A read byte is
 * requested with ACK (phase READ, 0x50 expected) while more follow and with NACK (READ_LAST,
 * 0x58) for the last one, so the ACK/NACK of each byte is checked against its position.
 * Nothing else runs while the ISR does, so the state is used without volatile here.
 */
ISR(TWI_vect)
{
    twi_state_t *t;
    TWI_STATE_PTR(t);
    const uint8_t code = TWSR & TWI_STATUS_MASK;
    const uint8_t phase = t->phase;
    const uint8_t expect = (uint8_t)(phase & TWI_STATUS_MASK);
    uint8_t cr = TWI_CR_GO;
    uint8_t next;
    status_t err = STATUS_BUS;

    if (phase == TWI_PH_IDLE) {
        /* Idle: only a bus error (0x00) can set TWINT here. Release the lines; no transfer to
         * report on. */
        TWCR = TWI_CR_STOP;
        return;
    }
    if (code != expect) {
        if (((phase & TWI_PH_NACK_OK) != 0u) && (code == (uint8_t)(expect + 8u))) {
            err = STATUS_NACK;  /* 0x20 / 0x30 / 0x48 */
        }
        goto end;
    }

    if (phase <= TWI_PH_RESTART) {
        /* START: SLA+W when there is something to write, else SLA+R; repeated START: SLA+R */
        uint8_t sla = t->sla_w;
        next = TWI_PH_SLA_R;
        if ((phase == TWI_PH_START) && (t->wlen != 0u)) {
            next = TWI_PH_SLA_W;
        } else {
            sla |= 1u;
        }
        TWDR = sla;
    } else if (phase <= TWI_PH_WRITE) {
        /* SLA+W or a data byte acknowledged: the next byte, the repeated START, or done */
        const uint8_t i = t->idx;
        if (i < t->wlen) {
            TWDR = t->wdata[i];
            t->idx = (uint8_t)(i + 1u);
            next = TWI_PH_WRITE;
        } else if (t->rlen != 0u) {
            t->idx = 0u;
            next = TWI_PH_RESTART;
            cr = TWI_CR_START;
        } else {
            err = STATUS_OK;
            goto end;
        }
    } else {
        /* SLA+R acknowledged, or a byte received */
        uint8_t i = t->idx;
        if (phase != TWI_PH_SLA_R) {
            t->rdata[i] = TWDR;
            i++;
            t->idx = i;
        }
        if (phase == TWI_PH_READ_LAST) {
            err = STATUS_OK;
            goto end;
        }
        /* TWEA = 1 acknowledges the byte to come; 0 marks it as the last (DS 0x40, 0x50 rows) */
        next = TWI_PH_READ_LAST;
        if ((uint8_t)(t->rlen - i) > 1u) {
            next = TWI_PH_READ;
            cr = TWI_CR_ACK;
        }
    }
    t->phase = next;
    TWCR = cr;
    return;

end:
    /* End of the transfer. After success or NACK TWSTO sends the STOP. After 0x38 (lost
     * arbitration: now a non-addressed slave) and 0x00 (bus error) TWSTO|TWINT releases SDA and
     * SCL without a STOP on the bus (DS status tables, HARDWARE.md 5.2). */
    TWCR = TWI_CR_STOP;
    twi_finish(t, err);
}
