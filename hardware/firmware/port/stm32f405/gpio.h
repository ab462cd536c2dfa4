/* Pin configuration helpers for the real board. */
#ifndef GPIO_H
#define GPIO_H

#include <stdint.h>

#include "stm32f4.h"

typedef enum { PIN_OUT, PIN_OUT_OPEN_DRAIN, PIN_AF, PIN_AF_OPEN_DRAIN } pin_kind;

static inline void gpio_write(char port, uint32_t pin, int high) {
    GPIO_BSRR(port) = high ? (1u << pin) : (1u << (pin + 16u));
}

static inline int gpio_read(char port, uint32_t pin) { return (int)(GPIO_IDR(port) >> pin & 1u); }

/* Mode, output type, speed (high for AF), pull-up for open drain, alternate function. */
static inline void gpio_config(char port, uint32_t pin, pin_kind kind, uint32_t af) {
    uint32_t two = pin * 2u;
    int open_drain = kind == PIN_AF_OPEN_DRAIN || kind == PIN_OUT_OPEN_DRAIN;
    int output = kind == PIN_OUT || kind == PIN_OUT_OPEN_DRAIN;
    if (!output) {
        uint32_t shift = (pin % 8u) * 4u;
        GPIO_AFR(port, pin) = (GPIO_AFR(port, pin) & ~(0xFu << shift)) | (af << shift);
    }
    GPIO_OTYPER(port) = (GPIO_OTYPER(port) & ~(1u << pin)) | ((uint32_t)open_drain << pin);
    GPIO_OSPEEDR(port) |= 2u << two;
    GPIO_PUPDR(port) = (GPIO_PUPDR(port) & ~(3u << two)) |
                       ((open_drain ? GPIO_PULL_UP : 0u) << two);
    GPIO_MODER(port) = (GPIO_MODER(port) & ~(3u << two)) |
                       ((output ? GPIO_MODE_OUT : GPIO_MODE_AF) << two);
}

#endif
