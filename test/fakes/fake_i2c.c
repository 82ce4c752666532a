/**
 * @file fake_i2c.c
 * @brief The register-file fake.
 */
#include <string.h>
#include "fake_i2c.h"

fake_i2c_dev_t *fake_i2c_find(fake_i2c_t *f, uint8_t addr)
{
    for (uint8_t i = 0u; i < f->ndev; i++) {
        if (f->dev[i].addr == addr) {
            return &f->dev[i];
        }
    }
    return 0;
}

/* Count one byte on the bus; false once the injected NACK point is reached. */
static bool byte_ok(fake_i2c_t *f)
{
    f->bus_bytes++;
    if (f->nack_after < 0) {
        return true;
    }
    if (f->nack_after == 0) {
        f->nack_after = -1;  /* one failure, then the bus works again */
        return false;
    }
    f->nack_after--;
    return true;
}

static status_t fake_transfer(void *ctx, uint8_t addr, const uint8_t *wdata, uint8_t wlen,
                              uint8_t *rdata, uint8_t rlen)
{
    fake_i2c_t *f = (fake_i2c_t *)ctx;
    if (f->nlog < FAKE_I2C_LOG) {
        fake_i2c_xfer_t *x = &f->log[f->nlog++];
        x->addr = addr;
        x->wlen = wlen;
        x->rlen = rlen;
        memset(x->wdata, 0, sizeof x->wdata);
        memcpy(x->wdata, wdata, wlen < sizeof x->wdata ? wlen : sizeof x->wdata);
    }
    fake_i2c_dev_t *d = fake_i2c_find(f, addr);
    if (!byte_ok(f)) {
        return f->fail_with;
    }
    if (d == 0 || !d->present) {
        return STATUS_NACK;
    }
    for (uint8_t i = 0u; i < wlen; i++) {
        if (!byte_ok(f)) {
            return f->fail_with;
        }
        if (i == 0u) {
            d->ptr = wdata[0];
        } else {
            d->regs[d->ptr++] = wdata[i];
        }
    }
    if (rlen > 0u) {
        if (!byte_ok(f)) {  /* SLA+R */
            return f->fail_with;
        }
        for (uint8_t i = 0u; i < rlen; i++) {
            if (!byte_ok(f)) {
                return f->fail_with;
            }
            rdata[i] = d->regs[d->ptr++];
        }
    }
    return STATUS_OK;
}

static void fake_delay(void *ctx, uint16_t ms)
{
    fake_i2c_t *f = (fake_i2c_t *)ctx;
    f->delay_total_ms += ms;
}

static status_t fake_recover(void *ctx)
{
    fake_i2c_t *f = (fake_i2c_t *)ctx;
    f->recoveries++;
    return STATUS_OK;
}

void fake_i2c_init(fake_i2c_t *f)
{
    memset(f, 0, sizeof *f);
    f->nack_after = -1;
    f->fail_with = STATUS_NACK;
    f->bus.transfer = fake_transfer;
    f->bus.delay_ms = fake_delay;
    f->bus.recover = fake_recover;
    f->bus.ctx = f;
}

fake_i2c_dev_t *fake_i2c_add(fake_i2c_t *f, uint8_t addr)
{
    fake_i2c_dev_t *d = &f->dev[f->ndev++];
    memset(d, 0, sizeof *d);
    d->addr = addr;
    d->present = true;
    return d;
}

int16_t fake_i2c_last_write(const fake_i2c_t *f, uint8_t addr, uint8_t reg)
{
    int16_t v = -1;
    for (uint16_t i = 0u; i < f->nlog; i++) {
        const fake_i2c_xfer_t *x = &f->log[i];
        if (x->addr == addr && x->wlen == 2u && x->rlen == 0u && x->wdata[0] == reg) {
            v = x->wdata[1];
        }
    }
    return v;
}
