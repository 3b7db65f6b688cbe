/*
 * The MPU-6000 on the APM 2.6's SPI bus (InvenSense MPU-6000/6050 Product Specification
 * rev. 3.4 and Register Map rev. 4.2), as the firmware sees it:
 *  - chip select PB0 (D53), active low; SPI mode 0/3, MSB first; the first byte of a
 *    transaction is the register address, bit 7 set for a read; the address then
 *    auto-increments (Register Map, 7.5 "SPI interface");
 *  - a register file of 128 bytes with the reset values of the Register Map (PWR_MGMT_1 =
 *    0x40: asleep; WHO_AM_I = 0x68 unless the model is told otherwise); DEVICE_RESET
 *    (PWR_MGMT_1 bit 7) restores them and reads back set for 100 ms;
 *  - the sample rate = gyroscope output rate / (1 + SMPLRT_DIV), the output rate 8 kHz with
 *    DLPF_CFG 0 or 7 and 1 kHz otherwise (Register Map, 4.2 and 4.3);
 *  - a new sample at every sample instant while awake (SLEEP = 0): ACCEL_XOUT_H (0x3B) ..
 *    GYRO_ZOUT_L (0x48), 14 big-endian bytes (accel xyz, temperature, gyro xyz), from the
 *    board's sample callback; DATA_RDY_INT in INT_STATUS (0x3A) set, cleared by reading it
 *    (or by any read with INT_RD_CLEAR);
 *  - the INT pin -- PE6 / INT6 on the APM 2.6 (ArduPilot AP_HAL_AVR: MPU6000_DRDY_PIN 70,
 *    attached to INT6) -- pulsed for 50 us at each sample when DATA_RDY_EN (INT_ENABLE bit
 *    0), held until cleared with LATCH_INT_EN, inverted with INT_LEVEL (INT_PIN_CFG 0x37);
 *  - a read transaction latches the data registers at its first data byte (the burst is
 *    one sample, as the chip's shadow registers make it).
 * INT6's low-level mode is not polled each cycle (avr_extint_set_strict_lvl_trig off): a
 * firmware that uses it sees a low level as one falling edge.
 * The model counts samples, burst reads of 0x3B and samples lost (a new sample before the
 * previous one was read): the board's overrun figure.
 */
#ifndef SYMQUAD_PIL_MPU6000_H
#define SYMQUAD_PIL_MPU6000_H

#include "board.h"

enum {
  MPU_SMPLRT_DIV = 0x19, MPU_CONFIG = 0x1A, MPU_GYRO_CONFIG = 0x1B, MPU_ACCEL_CONFIG = 0x1C,
  MPU_INT_PIN_CFG = 0x37, MPU_INT_ENABLE = 0x38, MPU_INT_STATUS = 0x3A,
  MPU_ACCEL_XOUT_H = 0x3B, MPU_USER_CTRL = 0x6A, MPU_PWR_MGMT_1 = 0x6B, MPU_PWR_MGMT_2 = 0x6C,
  MPU_WHO_AM_I = 0x75
};

#define MPU_RESET_S 0.100       /* DEVICE_RESET reads back set for this long */
#define MPU_INT_PULSE_S 50e-6   /* INT pulse width without LATCH_INT_EN */

/* the sample source: 14 data bytes for the sample instant t (s) at full-scale settings
 * gyro_fs_sel, accel_afs_sel (GYRO_CONFIG/ACCEL_CONFIG bits 4:3) */
typedef void (*mpu6000_sample_fn)(void *ctx, double t, int gyro_fs_sel, int accel_afs_sel,
                                  uint8_t out[14]);
/* called at every sample instant and at the first data byte of every burst read of 0x3B
 * (the burst's sample instant: latch_at) */
typedef void (*mpu6000_event_fn)(void *ctx, avr_cycle_count_t when);

typedef struct mpu6000 {
  avr_t *avr;
  avr_irq_t *irq;               /* own: [0] byte from the master, [1] chip select */
  avr_irq_t *miso;              /* the AVR's SPI_IRQ_INPUT */
  avr_irq_t *int_pin;           /* PE6 */
  uint8_t reg[128];
  uint8_t data[14];             /* the current sample */
  avr_cycle_count_t data_at, latch_at;   /* the instants of the current and the latched sample */
  uint8_t who_am_i;
  int selected, nbyte, addr, read, latched_read;
  uint8_t latch[14];
  avr_cycle_count_t reset_until, dead_from;
  int int_level;                /* the INT pin's electrical level */
  int unread;                   /* a sample not yet burst-read */
  unsigned long long samples, bursts, lost, config_writes;
  avr_cycle_count_t first_awake;
  mpu6000_sample_fn sample;
  mpu6000_event_fn on_sample, on_burst, on_lost;
  void *ctx;
} mpu6000;

/* attach to the AVR's SPI bus, PB0 and PE6; dead_at_s < 0: never stops answering */
int mpu6000_init(mpu6000 *m, avr_t *avr, uint8_t who_am_i, double dead_at_s,
                 mpu6000_sample_fn sample, void *ctx);

/* the sample period the registers select now (s) */
double mpu6000_sample_period(const mpu6000 *m);

#endif
