/* STM32 HAL port (sketch for an STM32F4 with STM32Cube HAL): TIM2 is the 1 MHz free-running
 * clock, TIM3 channel 1 drives the ITV0030 PWM input, TIM6 fires every 35 ms and calls
 * pj_rig_tick(), USART2 receives into pj_rig_feed() from its RX interrupt, I2C1 reads the
 * MPU6050. Fill in the handles from your CubeMX project; this file is not built on the host.
 *
 * The MPU6050 gives angular rate directly (gyro z, 131 LSB/(deg/s) at +-250 deg/s); the angle
 * comes from integrating it with the accelerometer as a drift reference (complementary filter),
 * as the paper's rig reports both every 35 ms. */
#include "pj_hal.h"
#include "pj_rig.h"
#include "stm32f4xx_hal.h"

extern TIM_HandleTypeDef htim2, htim3, htim6;
extern UART_HandleTypeDef huart2;
extern I2C_HandleTypeDef hi2c1;
extern pj_rig g_rig;
int mpu6050_read(I2C_HandleTypeDef *i2c, float *angle, float *velocity); /* your driver */

uint32_t pj_hal_micros(void) { return __HAL_TIM_GET_COUNTER(&htim2); }
int pj_hal_read_imu(float *angle, float *velocity) { return mpu6050_read(&hi2c1, angle, velocity); }
void pj_hal_set_pwm(uint16_t pwm) { __HAL_TIM_SET_COMPARE(&htim3, TIM_CHANNEL_1, pwm); }
void pj_hal_vent(int open) { HAL_GPIO_WritePin(GPIOB, GPIO_PIN_0, open ? GPIO_PIN_SET : GPIO_PIN_RESET); }
void pj_hal_uart_write(const uint8_t *d, size_t n) { HAL_UART_Transmit(&huart2, (uint8_t *)d, (uint16_t)n, 10); }

void HAL_TIM_PeriodElapsedCallback(TIM_HandleTypeDef *htim) {
    if (htim == &htim6) pj_rig_tick(&g_rig);
}
