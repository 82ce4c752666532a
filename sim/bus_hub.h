/**
 * @file bus_hub.h
 * @brief The board's I2C bus: sits between simavr's TWI master and the slave parts, fixes
 * simavr 1.6's TWI bugs (SIMAVR.md fixes 1 and 2) and injects bus faults.
 *
 * Master messages (TWI 0's TWI_IRQ_OUTPUT) go to every attached port; the replies of all
 * ports to one message are combined as the wired-AND bus would (any ACK wins, read bytes are
 * ANDed) and raised once into TWI_IRQ_INPUT, so a silent slave can never erase another one's
 * ACK.
 *
 * Faults (all survive MCU resets; a power cycle releases SDA holds, the rest stay):
 * - port absent: the device is unplugged from the bus (it sees nothing and says nothing);
 * - address absent: every transfer to that 7-bit address goes unanswered (no slave sees it);
 * - NACK the n-th byte to an address (address bytes and written bytes count, from 1; once);
 * - a NACK storm: for a time, every address byte and written byte to an address is NACKed
 *   with a probability (drawn from the hub's seed); the device hears none of them and keeps
 *   its registers;
 * - a glitch in the middle of a burst: at the k-th data byte of the next transfer to an
 *   address that gets that far, the slave lets go of the transfer as if a glitch on the lines
 *   had been a STOP (a read byte and the rest of the burst read 0xFF, a written byte is
 *   NACKed and not heard), or it stops mid-byte holding SDA low (released by SCL clocks);
 * - SDA held low: the master loses arbitration (TWSR 0x38) at the first 1 bit it sends, as
 *   silicon does, and PC4 reads low when taken as a GPIO. A "mid-byte" hold is released
 *   after k SCL clocks made on PC5 by the firmware (TWEN = 0, DDRC5 toggled), a "stuck" hold
 *   only when its time runs out.
 *
 * The hub object outlives the avr_t: bus_hub_connect() wires it to each new instance.
 */
#ifndef BUS_HUB_H
#define BUS_HUB_H

#include <stdbool.h>
#include <stdint.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_irq.h>

#define BUS_HUB_MAX_PORTS 4

typedef struct bus_hub bus_hub_t;

/** Counters for tests and diagnostics. */
typedef struct {
    uint32_t starts;          /**< address bytes sent by the master */
    uint32_t acked_starts;
    uint32_t bytes_written;
    uint32_t bytes_read;
    uint32_t stops;
    uint32_t arbitration_lost; /**< statuses turned into 0x38 by an SDA hold */
    uint32_t slaw_fixed;       /**< statuses rewritten by fix 2 */
    uint32_t scl_clocks;       /**< SCL pulses made on PC5 as a GPIO */
    uint32_t injected_nacks;   /**< by `nack` and by storms */
    uint32_t storm_bytes;      /**< bytes to a storm's address while it lasted */
    uint32_t storm_nacks;      /**< of which NACKed */
    uint32_t glitches;         /**< glitches that fired */
    uint32_t ssd1306_refused;  /**< control bytes simavr's SSD1306 part would abort() on */
} bus_hub_stats_t;

/** @brief New hub; @p seed draws the clock count of "mid-byte" SDA holds. */
bus_hub_t *bus_hub_new(uint32_t seed);

/** @brief Free the hub (the avr_t's irqs are freed with the avr_t). */
void bus_hub_free(bus_hub_t *h);

/** @brief Register a slave port once (name: "imu", "oled", ...); returns its index or -1. */
int bus_hub_port_add(bus_hub_t *h, const char *name);

/** @brief Index of the port called @p name, -1 if none. */
int bus_hub_port_find(const bus_hub_t *h, const char *name);

/**
 * @brief Wire the hub to a new avr_t: TWI 0 output/input/status, the TWCR write fix, the
 * PINC/DDRC/PORTC hooks for SDA/SCL. Allocates fresh port irqs (valid until the next call).
 */
void bus_hub_connect(bus_hub_t *h, struct avr_t *avr);

/** @brief irq the hub raises master messages on, for the slave of @p port to listen to. */
avr_irq_t *bus_hub_port_to_slave(bus_hub_t *h, int port);

/** @brief irq the slave of @p port raises its replies (ACK, read data) into. */
avr_irq_t *bus_hub_port_from_slave(bus_hub_t *h, int port);

/** @brief To be called after every MCU reset (pins and TWI state are cleared by simavr). */
void bus_hub_mcu_reset(bus_hub_t *h);

/** @brief Power cycle of the whole board: slaves let go of SDA. */
void bus_hub_power_cycle(bus_hub_t *h);

/**
 * @brief Unplug (true) or plug in the device of @p port. A device plugged back in has seen no
 * START: it is told a STOP (alone), so it does not take the bytes of a transfer that is on the
 * wire for its own. (Its power-on state is the board's business: sim_board.c.)
 */
void bus_hub_set_port_absent(bus_hub_t *h, int port, bool absent);

/** @brief Whether the device of @p port is unplugged. */
bool bus_hub_port_is_absent(const bus_hub_t *h, int port);

/** @brief Make every transfer to the 7-bit address @p addr7 go unanswered (or not). */
void bus_hub_set_addr_absent(bus_hub_t *h, uint8_t addr7, bool absent);

/** @brief NACK the @p n-th byte (n >= 1) sent to @p addr7 from now on; n = 0 disarms. */
void bus_hub_nack_nth(bus_hub_t *h, uint8_t addr7, uint32_t n);

/**
 * @brief NACK storm: for @p dur_ns from now every address byte and every written byte to
 * @p addr7 is NACKed with probability @p p (0 < p <= 1; draws from the hub's seed). A NACKed
 * address byte leaves the whole transfer unheard; reads of an acknowledged transfer are not
 * touched (the slave drives them). dur_ns = 0 ends a storm. One storm at a time.
 */
void bus_hub_nack_storm(bus_hub_t *h, uint8_t addr7, uint64_t dur_ns, double p);

/** Longest SDA hold of a glitch (bus_hub_glitch with hold_clocks != 0), ns. */
#define BUS_HUB_GLITCH_HOLD_NS 2000000000ull

/**
 * @brief Arm a one-shot glitch at the @p k-th data byte (k >= 1; read or written, the address
 * byte not counted) of the next transfer to @p addr7 that has that many; k = 0 disarms.
 * @param hold_clocks 0: the slave lets go (as on a STOP): that byte and the rest of the burst
 *                    read 0xFF, or a written byte is NACKed; k > 0: besides, it holds SDA low
 *                    mid-byte until the k-th SCL clock or BUS_HUB_GLITCH_HOLD_NS; -1: k drawn
 *                    in 1..9.
 */
void bus_hub_glitch(bus_hub_t *h, uint8_t addr7, uint32_t k, int hold_clocks);

/** @brief When the glitch armed last fired (simulated ns), UINT64_MAX if it has not (yet). */
uint64_t bus_hub_glitch_fired_ns(const bus_hub_t *h);

/**
 * @brief When SDA was last released (simulated ns), UINT64_MAX if never.
 * @param by_clocks if not NULL: true when SCL clocks released it (not its time or a power cycle)
 */
uint64_t bus_hub_sda_released_ns(const bus_hub_t *h, bool *by_clocks);

/**
 * @brief Hold SDA low from now for at most @p dur_ns.
 * @param clocks 0: stuck for the whole time; k > 0: a slave mid-byte, released by the k-th
 *               SCL clock (or when the time runs out); -1: mid-byte with k drawn in 1..9.
 * @return the clock count in force (0 for stuck).
 */
int bus_hub_sda_hold(bus_hub_t *h, uint64_t dur_ns, int clocks);

/**
 * @brief Protect simavr's SSD1306 part (0x3C/0x3D): it calls abort() on a control byte other
 * than 0x00 / 0x40 (e.g. 0x80, Co = 1, which silicon accepts). With the guard on, such a byte
 * is NACKed, not delivered, and counted in ssd1306_refused, so the run goes on and reports it.
 */
void bus_hub_set_ssd1306_guard(bus_hub_t *h, bool on);

/** @brief True while SDA is held low. */
bool bus_hub_sda_is_held(const bus_hub_t *h);

/** @brief Release time-limited holds that are due; call between run slices. */
void bus_hub_poll(bus_hub_t *h);

/** @brief Simulated time (ns) of the next hub event, UINT64_MAX if none. */
uint64_t bus_hub_next_event_ns(const bus_hub_t *h);

/** @brief Counters since the hub was made. */
const bus_hub_stats_t *bus_hub_stats(const bus_hub_t *h);

/** @brief Optional trace of bus events (one line each) for --log; NULL disables. */
void bus_hub_set_trace(bus_hub_t *h, void (*trace)(void *ctx, const char *text), void *ctx);

#endif /* BUS_HUB_H */
