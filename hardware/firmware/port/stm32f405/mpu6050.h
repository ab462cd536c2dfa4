/* MPU6050 on I2C1 (address 0x68, AD0 low), read once per period: the joint's rate from the gyro
 * and its angle from a complementary filter.
 *
 * Mounting: on the driving pulley, the pulley's axis along the sensor's z axis and horizontal
 * (the joint turns in a vertical plane), so the accelerometer's x-y plane sees gravity turn with
 * the joint. Then, with T = 35 ms:
 *
 *   rate    w_k   = sign * (gz_k - bias) / 16.4 deg/s per LSB      (+-2000 deg/s, DLPF 44 Hz)
 *   tilt    phi_k = atan2(ax_k, ay_k) - phi_0                      (unwrapped near the prediction)
 *   angle   pred  = th_(k-1) + T (w_k + w_(k-1)) / 2               (trapezoidal gyro integration)
 *           th_k  = pred + T / (tau + T) (phi_k - pred)           (tau = PJ_IMU_TAU_S, 1 s)
 *
 * bias and phi_0 are the means over the first PJ_IMU_CAL_PERIODS periods after power-up, when
 * the joint rests vented at its 0 stop: the angle is 0 there, as the protocol expects. Until then
 * (and after any bus error or a saturated gyro, |rate| >= 34.9 rad/s) the reading fails, which the
 * rig turns into a SENSOR fault when armed. The accelerometer also sees the pulley's centripetal
 * and tangential acceleration (omega^2 r, alpha r at the sensor's offset r from the axis): the
 * 1 s time constant keeps that out of the angle during a step. Mounted with a vertical axis,
 * gravity gives no angle reference: build with -DPJ_IMU_TAU_S=0 for pure gyro integration. */
#ifndef MPU6050_H
#define MPU6050_H

#include <stdint.h>

#ifndef PJ_IMU_TAU_S
#define PJ_IMU_TAU_S 1.0f
#endif
#ifndef PJ_IMU_SIGN
#define PJ_IMU_SIGN 1.0f /* -1 if the sensor's z axis points the other way */
#endif
#define PJ_IMU_CAL_PERIODS 32u

/* I2C1 at 400 kHz (pclk1_hz is APB1's clock; hclk_hz the core's, for the DWT cycle counter that
 * bounds every wait in time), a bus recovery, and the sensor's configuration; a missing sensor
 * is retried at every read. */
void mpu6050_init(uint32_t hclk_hz, uint32_t pclk1_hz, float period_s);
/* 0 and the estimate, or -1 (bus error, calibrating, saturated). */
int mpu6050_read(float *angle, float *velocity);

#endif
