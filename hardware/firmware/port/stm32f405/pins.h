/* Pin map of the real board (an STM32F405/F407, e.g. an STM32F4DISCOVERY or a pyboard-class board;
 * all pins are free on the Discovery). See docs/hardware.md for the wiring.
 *
 *   PA9   USART1_TX (AF7)  -> host RX   (3.3 V USB-serial adapter, 115200 8N1)
 *   PA10  USART1_RX (AF7)  <- host TX
 *   PC6   TIM3_CH1  (AF2)  -> valve PWM, 21 kHz, duty = pwm / 1000 (RC filter to the ITV0030's input)
 *   PB0   GPIO out         -> exhaust valve driver: high = energised = exhaust closed
 *   PB8   I2C1_SCL  (AF4)  <-> MPU6050 SCL (open drain, 4.7 kOhm pull-up to 3.3 V)
 *   PB9   I2C1_SDA  (AF4)  <-> MPU6050 SDA (open drain, 4.7 kOhm pull-up to 3.3 V)
 *
 * Safe at reset: every pin is a floating input until the firmware runs, so PC6 and PB0 need
 * pull-downs on the board (10 kOhm): the valve input at 0 V and a normally-open exhaust valve
 * de-energised, i.e. the muscle vented. The firmware drives both low first thing in Reset_Handler. */
#ifndef PINS_H
#define PINS_H

#define PIN_UART_TX 'A', 9u
#define PIN_UART_RX 'A', 10u
#define PIN_VALVE_PWM 'C', 6u
#define PIN_EXHAUST 'B', 0u
#define PIN_I2C_SCL 'B', 8u
#define PIN_I2C_SDA 'B', 9u
#define AF_USART1 7u
#define AF_TIM3 2u
#define AF_I2C1 4u

#endif
