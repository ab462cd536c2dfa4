"""The real-board firmware (`BOARD=stm32f405`), unmodified, on an emulated STM32F405.

unicorn executes the Cortex-M4 code (`_cpu`); memory-mapped models (`_bus` their interface and
the time base, `_scs` SysTick, NVIC, SCB and DWT, `_rcc` clocks and flash, `_gpio_tim` pins and
the valve PWM, `_i2c` and `_mpu6050` the sensor bus, `_iwdg`,
`_usart` and its pseudo-terminal) stand for the chip's peripherals, `_plant` for the rig behind
the pins, `_board` puts them on one bus, `_run` paces them against the wall clock. The command is
`python -m pamjax.hardware.rehost` (`pamjax.cli._rehost`).
"""
