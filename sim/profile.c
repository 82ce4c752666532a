/*
 * profile.c - GPIOR0 cycle markers and SRAM paint (see profile.h).
 */
#include "profile.h"

#include <simavr/sim_io.h>

#define REG_GPIOR0 0x3Eu

static void profile_gpior0_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    profile_t *p = param;
    avr->data[addr] = v;  /* the firmware may read GPIOR0 back */
    p->writes++;
    profile_marker_t *m = &p->m[v & 0x7Fu];
    if (!(v & 0x80u)) {
        m->open = true;
        m->open_at = avr->cycle;
        return;
    }
    if (!m->open) {
        p->unmatched_ends++;
        return;
    }
    uint64_t d = avr->cycle - m->open_at;
    m->open = false;
    if (m->count == 0 || d < m->min) {
        m->min = d;
    }
    if (d > m->max) {
        m->max = d;
    }
    m->sum += d;
    m->count++;
}

void profile_attach(profile_t *p, struct avr_t *avr)
{
    for (int i = 0; i < 128; i++) {
        p->m[i].open = false;  /* a stage cut by a power cycle is not counted */
    }
    avr_register_io_write(avr, REG_GPIOR0, profile_gpior0_write, p);
}

void profile_print(const profile_t *p, FILE *out)
{
    fprintf(out, "profile: marker     count   mean_cycles    min_cycles    max_cycles\n");
    bool any = false;
    for (int i = 0; i < 128; i++) {
        const profile_marker_t *m = &p->m[i];
        if (m->count == 0) {
            continue;
        }
        any = true;
        fprintf(out, "profile:   0x%02x %9llu %13.1f %13llu %13llu\n", i,
                (unsigned long long)m->count, (double)m->sum / (double)m->count,
                (unsigned long long)m->min, (unsigned long long)m->max);
    }
    if (!any) {
        fprintf(out, "profile: no complete marker pairs (%llu GPIOR0 writes)\n",
                (unsigned long long)p->writes);
    }
    if (p->unmatched_ends != 0) {
        fprintf(out, "profile: %llu end markers without a start\n",
                (unsigned long long)p->unmatched_ends);
    }
}

void stack_meter_measure(stack_meter_t *s, const struct avr_t *avr)
{
    if (s->start == 0 || s->start > avr->ramend) {
        return;
    }
    uint16_t a = s->start;
    while (a <= avr->ramend && avr->data[a] == PROFILE_PAINT) {
        a++;
    }
    uint16_t used = (uint16_t)(avr->ramend + 1u - a);
    uint16_t free_b = (uint16_t)(a - s->start);
    s->ramend = avr->ramend;
    if (!s->measured || used > s->peak_used) {
        s->peak_used = used;
        s->min_free = free_b;
    }
    s->measured = true;
}

void stack_meter_print(const stack_meter_t *s, FILE *out)
{
    if (!s->measured) {
        fprintf(out, "stack: unknown (no __bss_end/_end symbol; use --stack-start ADDR)\n");
        return;
    }
    fprintf(out, "stack: peak %u bytes used, %u free\n", (unsigned)s->peak_used,
            (unsigned)s->min_free);
}
