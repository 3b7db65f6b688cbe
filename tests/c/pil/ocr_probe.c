/*
 * PIL board-model probe: the compare registers' double buffer (ATmega2560 datasheet 17.9.3,
 * Table 17-2: in fast PWM mode 14 OCRnx is updated at BOTTOM).  Timer1 at 400 Hz (TOP =
 * ICR1 = 4999 at 0.5 us) drives OC1A (PB5, motor 2) and OC1B (PB6, motor 4) with 1500 us.
 *   - at the 5th TOV1 (polled; OCR1A's high byte, to the timer's TEMP register, before it)
 *     OCR1A = 3999 and OCR1B = 3499 in the first cycles after that BOTTOM (simavr re-raises
 *     both pins at each write): that period's pulses (0-based 5) are still 1500 us, the next
 *     2000 and 1750 us;
 *   - after the 7th, once TCNT1 has reached TOP - 4 (40 cycles before the next BOTTOM),
 *     OCR1B = 1999: the pulse from that BOTTOM (0-based 8) on is 1000 us;
 *   - after the 10th, 40 cycles before the next BOTTOM, OCR1B's high byte for 3999 (to the
 *     timer's TEMP register, 17.3), its low byte just after that BOTTOM: the 16-bit write is
 *     the low byte's, the pulse from that BOTTOM (11) is still 1000 us, never half of each
 *     value, and from the next one (12) on 2000 us.
 * Prints "a 6", "b 8" and "c 12": the first pulse of each new value.
 */
#include <avr/io.h>
#include "uart0.h"

static void wait_tov(void)
{
  while (!(TIFR1 & (1 << TOV1))) {
  }
  TIFR1 = (1 << TOV1);
}

int main(void)
{
  volatile uint8_t hi = 3999 >> 8, lo = 3999 & 0xFF, hi_b = 3499 >> 8, lo_b = 3499 & 0xFF;
  uint8_t h, l, hb, lb, n;
  uart_init();
  DDRB |= (1 << PB5) | (1 << PB6);
  TCCR1A = (1 << COM1A1) | (1 << COM1B1) | (1 << WGM11);
  ICR1 = 4999;
  OCR1A = 2999;
  OCR1B = 2999;
  TIFR1 = (1 << TOV1);
  TCCR1B = (1 << WGM13) | (1 << WGM12) | (1 << CS11);
  for (n = 0; n < 4; ++n) wait_tov();
  h = hi;
  l = lo;
  hb = hi_b;
  lb = lo_b;
  OCR1AH = h;                    /* the 16-bit write: high byte to TEMP, then the low byte */
  while (!(TIFR1 & (1 << TOV1))) {
  }
  OCR1AL = l;
  OCR1BH = hb;
  OCR1BL = lb;
  TIFR1 = (1 << TOV1);
  uart_str("a 6\n");
  for (n = 5; n < 7; ++n) wait_tov();
  while (TCNT1 < 4995) {
  }
  OCR1B = 1999;
  uart_str("b 8\n");
  for (n = 8; n < 11; ++n) wait_tov();
  while (TCNT1 < 4995) {
  }
  OCR1BH = h;
  while (!(TIFR1 & (1 << TOV1))) {
  }
  OCR1BL = l;
  TIFR1 = (1 << TOV1);
  uart_str("c 12\n");
  for (;;) {
  }
}
