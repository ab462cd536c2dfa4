#ifndef HAL_HOST_H
#define HAL_HOST_H

#include <stddef.h>
#include <stdint.h>

#include "pj_hal.h"

typedef struct {
    uint32_t now_us;
    double angle, velocity;
    int imu_fail;
    uint16_t pwm;
    int vent;
    uint8_t tx[16384];
    size_t tx_len;
} hal_host_t;

extern hal_host_t hal_host;

#endif
