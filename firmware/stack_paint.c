/**
 * @file stack_paint.c
 * @brief Fill the free SRAM (from the end of .bss/.noinit to the top of the stack) with 0xC5
 * before anything runs, so that the simulated board (`marg-sim --stack`) can measure the peak
 * stack use as the lowest byte that is no longer 0xC5.
 */
#include <stdint.h>

void stack_paint(void) __attribute__((naked, used, section(".init1")));

/* .init1 runs before the stack pointer and r1 are set up: registers only, in assembly. */
void stack_paint(void)
{
    __asm__ __volatile__(
        "    ldi r30, lo8(_end)      \n"
        "    ldi r31, hi8(_end)      \n"
        "    ldi r24, 0xC5           \n"
        "    ldi r25, hi8(__stack)   \n"
        "1:  st  Z+, r24             \n"
        "    cpi r30, lo8(__stack)   \n"
        "    cpc r31, r25            \n"
        "    brlo 1b                 \n"
        "    breq 1b                 \n"
        ::: "r24", "r25", "r30", "r31", "memory");
}
