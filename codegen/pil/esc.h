/*
 * The ESCs on the APM 2.6's outputs: one pulse per PWM period on each output, its width in
 * CPU cycles (1/16 us) and its period; the motor model gets each width at the pulse's
 * falling edge, when an ESC has it.
 *
 * The pulse starts on the pin's rising edge as the output-compare unit makes it (the timer's
 * compare-output IRQ, TIMER_IRQ_OUT_COMP + n, which simavr connects to the pin), counted
 * while the pin is an output (DDR bit set): with COMnx1 set the OC unit drives the pin and
 * PORT writes do not reach it (ATmega2560 datasheet 17.7.1) -- simavr 1.6's ioport still
 * forwards every PORT write to the pin's IRQ (the MPU-6000 chip select on PB0 would "cut"
 * the pulses on PB5 and PB6), so the model does not listen to the ioport.
 *
 * The width is the datasheet's: in fast PWM with TOP = ICRn (mode 14) OCRnx is double
 * buffered and updated at BOTTOM (17.9.3, Table 17-2), so the pulse of a period is OCRnx + 1
 * timer ticks of the value at that period's BOTTOM -- the value the model reads at the
 * rising edge, as the last 16-bit write left it: the high byte goes to the timer's TEMP
 * register and both reach OCRnx at the low byte's write (17.3), whereas simavr 1.6 stores the
 * high byte at once (a BOTTOM between the two stores would see half a write).  simavr 1.6 has no double buffer: an OCR change re-arms the compare within
 * the period it is written in (avr_timer_write_ocr -> avr_timer_reconfigure ->
 * avr_timer_tov), which shortens or stretches that period's pulse (past the period when the
 * new value is behind the counter) and can raise a second rising edge mid-period.  Rising
 * edges away from the timer's BOTTOM (simavr's tov_base) are such artefacts and are not
 * pulses, and so is a second rising edge at the BOTTOM of a pulse already counting (a write
 * in the cycles after BOTTOM, before the output's compare match: the hardware has latched the
 * older value); a falling edge that disagrees with the width by more than a tick is counted as a
 * simavr re-arm (the figure `rearmed`).
 */
#ifndef SYMQUAD_PIL_ESC_H
#define SYMQUAD_PIL_ESC_H

#include "board.h"

#define ESC_N 4

typedef void (*esc_pulse_fn)(void *ctx, int ch, avr_cycle_count_t rise, avr_cycle_count_t width);

typedef struct esc_input {
  struct esc *owner;
  int ch;
  int level, counting;
  avr_cycle_count_t rise, last_rise, width;
  uint16_t ddr_addr;
  uint8_t ddr_mask;
  struct avr_timer_t *timer;
  int comp;
  uint32_t ocr;                     /* the compare register as its last 16-bit write left it */
} esc_input;

typedef struct esc {
  avr_t *avr;
  avr_irq_t *irq;
  esc_input in[ESC_N];
  double width_us[ESC_N];           /* the last complete pulse; 0 before the first */
  double period_us[ESC_N];          /* rising edge to rising edge, the last */
  double width_min_us[ESC_N], width_max_us[ESC_N];
  unsigned long long pulses[ESC_N], dropped[ESC_N], rearmed[ESC_N];
  esc_pulse_fn on_pulse;
  void *ctx;
} esc;

/* pins: ESC_N names such as "PB6"; oc: the pin's compare unit, such as "1B" (OCR1B) */
int esc_init(esc *e, avr_t *avr, char pins[ESC_N][8], char oc[ESC_N][8], esc_pulse_fn on_pulse,
             void *ctx);

#endif
