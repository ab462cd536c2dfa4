/* I2C1 master (polled, every wait bounded in time) and the MPU6050 estimator; see mpu6050.h. The I2C
 * sequences are RM0090's for the F4's I2C v1 (27.3.3 master transmitter, 27.3.3 master receiver
 * with the N > 2 and N = 1 endings). */
#include "mpu6050.h"

#include <math.h>

#include "gpio.h"
#include "pins.h"
#include "stm32f4.h"

#define MPU_ADDR 0x68u
#define REG_SMPLRT_DIV 0x19u
#define REG_CONFIG 0x1Au
#define REG_GYRO_CONFIG 0x1Bu
#define REG_ACCEL_CONFIG 0x1Cu
#define REG_ACCEL_XOUT_H 0x3Bu /* ax ay az temp gx gy gz, 14 bytes big-endian */
#define REG_PWR_MGMT_1 0x6Bu
#define REG_WHO_AM_I 0x75u
#define GYRO_LSB_PER_DPS 16.4f
#define I2C_WAIT_US 1000u /* per flag; a byte takes 22.5 us at 400 kHz */
#define BUS_HALF_US 5u    /* half an SCL period of the bus recovery (100 kHz) */

static uint32_t g_pclk1, g_cycles_per_us;
static float g_T;
static int g_ready;

/* Waits are bounded by time: the DWT cycle counter (core clock), not loop counts. */
static void cycle_counter_start(uint32_t hclk_hz) {
    g_cycles_per_us = hclk_hz / 1000000u;
    SCB_DEMCR |= SCB_DEMCR_TRCENA;
    DWT_CYCCNT = 0;
    DWT_CTRL |= DWT_CTRL_CYCCNTENA;
}

static int expired(uint32_t t0, uint32_t us) { return DWT_CYCCNT - t0 > us * g_cycles_per_us; }

static void delay_us(uint32_t us) {
    uint32_t t0 = DWT_CYCCNT;
    while (!expired(t0, us)) {
    }
}

static int wait_sr1(uint32_t bits) {
    uint32_t t0 = DWT_CYCCNT;
    for (;;) {
        uint32_t sr = I2C1_SR1;
        if (sr & I2C_SR1_ERRORS) return -1;
        if (sr & bits) return 0;
        if (expired(t0, I2C_WAIT_US)) return -1;
    }
}

/* After a STOP: the bus is free (BUSY clear) before the next START may be asked for. */
static int wait_idle(void) {
    uint32_t t0 = DWT_CYCCNT;
    while (I2C1_SR2 & I2C_SR2_BUSY)
        if (expired(t0, I2C_WAIT_US)) return -1;
    return 0;
}

/* A slave cut off mid-byte (a reset during a read) holds SDA low until it is clocked: up to
 * nine SCL pulses by hand, then a STOP (SDA rising while SCL is high). The pins then go back
 * to I2C1 and i2c_setup's SWRST clears the BUSY flag the analog filter latched meanwhile
 * (STM32F4 errata, "I2C analog filter may provide wrong value, locking BUSY flag"). */
static void bus_recover(void) {
    I2C1_CR1 = 0;
    gpio_write(PIN_I2C_SCL, 1);
    gpio_write(PIN_I2C_SDA, 1);
    gpio_config(PIN_I2C_SCL, PIN_OUT_OPEN_DRAIN, 0);
    gpio_config(PIN_I2C_SDA, PIN_OUT_OPEN_DRAIN, 0);
    delay_us(BUS_HALF_US);
    for (int i = 0; i < 9 && !gpio_read(PIN_I2C_SDA); i++) {
        gpio_write(PIN_I2C_SCL, 0);
        delay_us(BUS_HALF_US);
        gpio_write(PIN_I2C_SCL, 1);
        delay_us(BUS_HALF_US);
    }
    gpio_write(PIN_I2C_SCL, 0);
    delay_us(BUS_HALF_US);
    gpio_write(PIN_I2C_SDA, 0);
    delay_us(BUS_HALF_US);
    gpio_write(PIN_I2C_SCL, 1);
    delay_us(BUS_HALF_US);
    gpio_write(PIN_I2C_SDA, 1);
    delay_us(BUS_HALF_US);
    gpio_config(PIN_I2C_SCL, PIN_AF_OPEN_DRAIN, AF_I2C1);
    gpio_config(PIN_I2C_SDA, PIN_AF_OPEN_DRAIN, AF_I2C1);
}

static void i2c_setup(void) {
    uint32_t mhz = g_pclk1 / 1000000u;
    I2C1_CR1 = I2C_CR1_SWRST;
    I2C1_CR1 = 0;
    I2C1_CR2 = mhz;
    I2C1_CCR = I2C_CCR_FAST | (g_pclk1 / (3u * 400000u)); /* t_low = 2 t_high: 400 kHz */
    I2C1_TRISE = mhz * 300u / 1000u + 1u;                   /* 300 ns rise time, fast mode */
    I2C1_CR1 = I2C_CR1_PE;
}

static int fail(void) {
    I2C1_CR1 |= I2C_CR1_STOP;
    (void)wait_idle();
    bus_recover(); /* whatever the bus was left in */
    i2c_setup();   /* clears error flags and a confused state machine */
    return -1;
}

/* START, the address byte, wait for its ACK (ADDR set, not yet cleared). */
static int start(uint8_t addr_rw) {
    I2C1_CR1 |= I2C_CR1_START;
    if (wait_sr1(I2C_SR1_SB)) return -1;
    I2C1_DR = addr_rw;
    return wait_sr1(I2C_SR1_ADDR);
}

static int write_reg(uint8_t reg, uint8_t value) {
    if (I2C1_SR2 & I2C_SR2_BUSY) return fail();
    if (start(MPU_ADDR << 1)) return fail();
    (void)I2C1_SR2; /* clears ADDR */
    I2C1_DR = reg;
    if (wait_sr1(I2C_SR1_TXE)) return fail();
    I2C1_DR = value;
    if (wait_sr1(I2C_SR1_BTF)) return fail();
    I2C1_CR1 |= I2C_CR1_STOP;
    return wait_idle() ? fail() : 0;
}

/* Read n (1 or >= 3) registers from reg on. */
static int read_regs(uint8_t reg, uint8_t *buf, uint32_t n) {
    if (I2C1_SR2 & I2C_SR2_BUSY) return fail();
    if (start(MPU_ADDR << 1)) return fail();
    (void)I2C1_SR2;
    I2C1_DR = reg;
    if (wait_sr1(I2C_SR1_BTF)) return fail();
    I2C1_CR1 |= I2C_CR1_ACK;
    if (start((MPU_ADDR << 1) | 1u)) return fail();
    if (n == 1u) {
        I2C1_CR1 &= ~I2C_CR1_ACK; /* NACK the only byte: before ADDR is cleared */
        (void)I2C1_SR2;
        I2C1_CR1 |= I2C_CR1_STOP;
        if (wait_sr1(I2C_SR1_RXNE)) return fail();
        buf[0] = (uint8_t)I2C1_DR;
        return wait_idle() ? fail() : 0;
    }
    (void)I2C1_SR2;
    for (uint32_t i = 0; i + 3u < n; i++) {
        if (wait_sr1(I2C_SR1_RXNE)) return fail();
        buf[i] = (uint8_t)I2C1_DR;
    }
    if (wait_sr1(I2C_SR1_BTF)) return fail(); /* byte n-3 in DR, n-2 in the shift register */
    I2C1_CR1 &= ~I2C_CR1_ACK;
    buf[n - 3u] = (uint8_t)I2C1_DR;
    if (wait_sr1(I2C_SR1_BTF)) return fail();
    I2C1_CR1 |= I2C_CR1_STOP;
    buf[n - 2u] = (uint8_t)I2C1_DR;
    if (wait_sr1(I2C_SR1_RXNE)) return fail();
    buf[n - 1u] = (uint8_t)I2C1_DR;
    return wait_idle() ? fail() : 0;
}

static int configure(void) {
    uint8_t who = 0;
    if (read_regs(REG_WHO_AM_I, &who, 1u) || who != MPU_ADDR) return -1;
    return write_reg(REG_PWR_MGMT_1, 0x01u) ||  /* awake, clock from the x gyro's PLL */
           write_reg(REG_SMPLRT_DIV, 0x00u) ||  /* 1 kHz with the DLPF on */
           write_reg(REG_CONFIG, 0x03u) ||      /* DLPF 44 Hz (gyro delay 4.8 ms) */
           write_reg(REG_GYRO_CONFIG, 0x18u) || /* +-2000 deg/s */
           write_reg(REG_ACCEL_CONFIG, 0x08u)   /* +-4 g */
               ? -1
               : 0;
}

void mpu6050_init(uint32_t hclk_hz, uint32_t pclk1_hz, float period_s) {
    cycle_counter_start(hclk_hz);
    g_pclk1 = pclk1_hz;
    g_T = period_s;
    RCC_APB1ENR |= RCC_APB1_I2C1;
    RCC_APB1RSTR |= RCC_APB1_I2C1;
    RCC_APB1RSTR &= ~RCC_APB1_I2C1;
    bus_recover();
    i2c_setup();
    g_ready = configure() == 0;
}

static int16_t be16(const uint8_t *p) { return (int16_t)(((uint16_t)p[0] << 8) | p[1]); }

/* The estimator's state (mpu6050.h). */
static uint32_t cal_n;
static float cal_gz, cal_ax, cal_ay, bias, phi0, theta, rate_prev;

int mpu6050_read(float *angle, float *velocity) {
    uint8_t raw[14];
    if (!g_ready) g_ready = configure() == 0;
    if (!g_ready || read_regs(REG_ACCEL_XOUT_H, raw, sizeof raw)) {
        g_ready = 0;
        return -1;
    }
    int16_t gz = be16(raw + 12);
    if (gz == INT16_MAX || gz == INT16_MIN) return -1; /* beyond +-2000 deg/s */
    float ax = be16(raw), ay = be16(raw + 2);
    if (cal_n < PJ_IMU_CAL_PERIODS) { /* at rest after power-up: learn bias and phi_0 */
        cal_gz += gz;
        cal_ax += ax;
        cal_ay += ay;
        if (++cal_n < PJ_IMU_CAL_PERIODS) return -1;
        bias = cal_gz / PJ_IMU_CAL_PERIODS;
        phi0 = atan2f(cal_ax, cal_ay);
        return -1;
    }
    float rate = PJ_IMU_SIGN * ((float)gz - bias) * (3.14159265f / 180.0f) / GYRO_LSB_PER_DPS;
    float pred = theta + g_T * 0.5f * (rate + rate_prev);
    rate_prev = rate;
    if (PJ_IMU_TAU_S > 0.0f) {
        float phi = PJ_IMU_SIGN * (atan2f(ax, ay) - phi0);
        phi += 6.2831853f * roundf((pred - phi) / 6.2831853f);
        pred += g_T / (PJ_IMU_TAU_S + g_T) * (phi - pred);
    }
    theta = pred;
    *angle = theta;
    *velocity = rate;
    return 0;
}
