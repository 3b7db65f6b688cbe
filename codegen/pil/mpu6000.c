#include "mpu6000.h"

#include <string.h>
#include "avr_extint.h"
#include "avr_spi.h"
#include "sim_io.h"

static const char *mpu_irq_names[2] = {"8<mosi", "<cs"};

static void mpu_reset_regs(mpu6000 *m)
{
  memset(m->reg, 0, sizeof m->reg);
  m->reg[MPU_PWR_MGMT_1] = 0x40;          /* SLEEP */
  m->reg[MPU_WHO_AM_I] = m->who_am_i;
}

static int mpu_asleep(const mpu6000 *m)
{
  return (m->reg[MPU_PWR_MGMT_1] & 0x40) != 0 || m->avr->cycle < m->reset_until;
}

static int mpu_dead(const mpu6000 *m)
{
  return m->dead_from && m->avr->cycle >= m->dead_from;
}

double mpu6000_sample_period(const mpu6000 *m)
{
  const unsigned dlpf = m->reg[MPU_CONFIG] & 7u;
  const double out_hz = (dlpf == 0 || dlpf == 7) ? 8000.0 : 1000.0;
  return (1.0 + m->reg[MPU_SMPLRT_DIV]) / out_hz;
}

static void mpu_set_int(mpu6000 *m, int active)
{
  const int level = (m->reg[MPU_INT_PIN_CFG] & 0x80) ? !active : active;
  if (level != m->int_level) {
    m->int_level = level;
    avr_raise_irq(m->int_pin, (uint32_t)level);
  }
}

static avr_cycle_count_t mpu_int_end(avr_t *avr, avr_cycle_count_t when, void *param)
{
  mpu6000 *m = param;
  (void)avr;
  (void)when;
  if (!(m->reg[MPU_INT_PIN_CFG] & 0x20)) mpu_set_int(m, 0);
  return 0;
}

static void mpu_clear_int(mpu6000 *m)
{
  m->reg[MPU_INT_STATUS] &= (uint8_t)~1u;
  if (m->reg[MPU_INT_PIN_CFG] & 0x20) mpu_set_int(m, 0);
}

static avr_cycle_count_t mpu_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
  mpu6000 *m = param;
  const avr_cycle_count_t next = when + pil_cycles(avr, mpu6000_sample_period(m));
  if (mpu_dead(m)) {
    mpu_set_int(m, 0);
    return next;
  }
  if (!mpu_asleep(m)) {
    if (!m->first_awake) m->first_awake = when;
    m->sample(m->ctx, pil_seconds(avr, when), (m->reg[MPU_GYRO_CONFIG] >> 3) & 3,
              (m->reg[MPU_ACCEL_CONFIG] >> 3) & 3, m->data);
    memcpy(&m->reg[MPU_ACCEL_XOUT_H], m->data, 14);
    m->data_at = when;
    ++m->samples;
    if (m->unread) {
      ++m->lost;
      if (m->on_lost) m->on_lost(m->ctx, when);
    }
    m->unread = 1;
    if (m->on_sample) m->on_sample(m->ctx, when);
    m->reg[MPU_INT_STATUS] |= 1u;
    if (m->reg[MPU_INT_ENABLE] & 1u) {
      mpu_set_int(m, 1);
      if (!(m->reg[MPU_INT_PIN_CFG] & 0x20))
        avr_cycle_timer_register(avr, pil_cycles(avr, MPU_INT_PULSE_S), mpu_int_end, m);
    }
  }
  return next;
}

static uint8_t mpu_read(mpu6000 *m, int a)
{
  uint8_t v;
  a &= 0x7F;
  if (a >= MPU_ACCEL_XOUT_H && a < MPU_ACCEL_XOUT_H + 14) {
    if (!m->latched_read) {
      memcpy(m->latch, m->data, 14);
      m->latch_at = m->data_at;
      m->latched_read = 1;
      if (a == MPU_ACCEL_XOUT_H) {
        ++m->bursts;
        m->unread = 0;
        if (m->on_burst) m->on_burst(m->ctx, m->avr->cycle);
      }
    }
    v = m->latch[a - MPU_ACCEL_XOUT_H];
  } else {
    v = m->reg[a];
  }
  if (a == MPU_PWR_MGMT_1 && m->avr->cycle < m->reset_until) v |= 0x80;
  if (a == MPU_INT_STATUS || (m->reg[MPU_INT_PIN_CFG] & 0x10)) mpu_clear_int(m);
  return v;
}

static void mpu_write(mpu6000 *m, int a, uint8_t v)
{
  a &= 0x7F;
  if (a == MPU_WHO_AM_I || a == MPU_INT_STATUS || (a >= MPU_ACCEL_XOUT_H && a < MPU_ACCEL_XOUT_H + 14))
    return;                                 /* read-only */
  ++m->config_writes;
  if (a == MPU_PWR_MGMT_1 && (v & 0x80)) {
    mpu_reset_regs(m);
    m->reset_until = m->avr->cycle + pil_cycles(m->avr, MPU_RESET_S);
    mpu_set_int(m, 0);
    return;
  }
  m->reg[a] = v;
}

static void mpu_cs(struct avr_irq_t *irq, uint32_t value, void *param)
{
  mpu6000 *m = param;
  (void)irq;
  m->selected = !(value & 1u);
  m->nbyte = 0;
  m->latched_read = 0;
}

static void mpu_mosi(struct avr_irq_t *irq, uint32_t value, void *param)
{
  mpu6000 *m = param;
  uint8_t reply = 0;
  (void)irq;
  if (!m->selected) return;
  if (mpu_dead(m)) {
    avr_raise_irq(m->miso, 0xFF);           /* a dead chip: MISO floats high */
    return;
  }
  if (m->nbyte == 0) {
    m->read = (value & 0x80) != 0;
    m->addr = (int)(value & 0x7F);
  } else if (m->read) {
    reply = mpu_read(m, m->addr);
    m->addr = (m->addr + 1) & 0x7F;
  } else {
    mpu_write(m, m->addr, (uint8_t)value);
    m->addr = (m->addr + 1) & 0x7F;
  }
  ++m->nbyte;
  avr_raise_irq(m->miso, reply);
}

int mpu6000_init(mpu6000 *m, avr_t *avr, uint8_t who_am_i, double dead_at_s,
                 mpu6000_sample_fn sample, void *ctx)
{
  avr_irq_t *cs;
  memset(m, 0, sizeof *m);
  m->avr = avr;
  m->who_am_i = who_am_i;
  m->sample = sample;
  m->ctx = ctx;
  m->dead_from = dead_at_s >= 0 ? pil_cycles(avr, dead_at_s) + 1 : 0;
  mpu_reset_regs(m);
  m->irq = avr_alloc_irq(&avr->irq_pool, 0, 2, mpu_irq_names);
  m->miso = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
  m->int_pin = pil_pin_irq(avr, 'E', 6);
  cs = pil_pin_irq(avr, 'B', 0);
  if (!m->miso || !m->int_pin || !cs) return -1;
  avr_connect_irq(avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT), m->irq + 0);
  avr_connect_irq(cs, m->irq + 1);
  avr_irq_register_notify(m->irq + 0, mpu_mosi, m);
  avr_irq_register_notify(m->irq + 1, mpu_cs, m);
  m->selected = 0;
  /* simavr polls a low INT6 every cycle in the low-level mode (ISC6 = 00, the reset value)
     even while INT6 is masked: that costs 5x the simulation speed.  Without the strict
     level trigger a low level acts once, as a falling edge (avr_extint.c). */
  avr_extint_set_strict_lvl_trig(avr, 6, 0);
  avr_cycle_timer_register(avr, pil_cycles(avr, mpu6000_sample_period(m)), mpu_tick, m);
  return 0;
}
