#include "esc.h"

#include <string.h>
#include "avr_ioport.h"
#include "avr_timer.h"
#include "sim_io.h"

static const char *esc_irq_names[ESC_N] = {"<esc1", "<esc2", "<esc3", "<esc4"};

/* the falling edge of the pulse that started at in->rise, as the hardware makes it */
static avr_cycle_count_t esc_fall(avr_t *avr, avr_cycle_count_t when, void *param)
{
  esc_input *in = param;
  esc *e = in->owner;
  const int c = in->ch;
  const double us = (double)in->width * 1e6 / avr->frequency;
  (void)when;
  e->width_us[c] = us;
  if (!e->pulses[c] || us < e->width_min_us[c]) e->width_min_us[c] = us;
  if (!e->pulses[c] || us > e->width_max_us[c]) e->width_max_us[c] = us;
  ++e->pulses[c];
  if (e->on_pulse) e->on_pulse(e->ctx, c, in->rise, in->width);
  return 0;
}

/* a write of the compare register's low byte: the 16-bit write of the high byte written
 * before it (simavr keeps no TEMP register and stores the high byte at once) */
static void esc_ocr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
  esc_input *in = param;
  const avr_timer_comp_t *cp = &in->timer->comp[in->comp];
  (void)addr;
  in->ocr = v | (cp->r_ocrh ? (uint32_t)avr->data[cp->r_ocrh] << 8 : 0u);
}

static void esc_edge(struct avr_irq_t *irq, uint32_t value, void *param)
{
  esc_input *in = param;
  esc *e = in->owner;
  avr_timer_t *t = in->timer;
  const int v = (int)(value & 1u);
  const avr_cycle_count_t now = e->avr->cycle;
  (void)irq;
  /* simavr raises the output at every BOTTOM; one already high there (simavr applied a
   * compare write at once, not at BOTTOM as the hardware's double buffer does, and missed the
   * fall) still starts the hardware's next pulse */
  if (v == in->level && !(v && now - t->tov_base < t->cs_div_value)) return;
  /* a compare write just after BOTTOM (simavr re-raises the timer's outputs then) does not
   * change the pulse already counting from that BOTTOM: the double buffer gave it the value
   * the register held at BOTTOM -- every write of an instruction that started before the
   * BOTTOM's cycle (simavr runs the timer after it), none after */
  if (v && in->counting && in->rise == t->tov_base) return;
  in->level = v;
  if (!(e->avr->data[in->ddr_addr] & in->ddr_mask)) {     /* not an output: no pulse */
    in->counting = 0;
    return;
  }
  if (v) {
    if (now - t->tov_base >= t->cs_div_value) {             /* not at BOTTOM: a re-arm */
      ++e->dropped[in->ch];
      in->counting = 0;
      return;
    }
    if (in->last_rise) e->period_us[in->ch] = (double)(now - in->last_rise) * 1e6 / e->avr->frequency;
    /* the hardware raises the pin at BOTTOM itself (simavr a few cycles later, between
     * instructions): the pulse counts from there, to the cycle */
    in->last_rise = in->rise = t->tov_base;
    in->width = (avr_cycle_count_t)(in->ocr + 1u) * t->cs_div_value;
    if (in->width > t->tov_cycles) in->width = t->tov_cycles;
    in->counting = 1;
    avr_cycle_timer_register(e->avr, in->rise + in->width - now, esc_fall, in);
  } else if (in->counting) {
    const avr_cycle_count_t w = now - in->rise;
    in->counting = 0;
    if (w + t->cs_div_value <= in->width || w >= in->width + t->cs_div_value) ++e->rearmed[in->ch];
  }
}

int esc_init(esc *e, avr_t *avr, char pins[ESC_N][8], char oc[ESC_N][8], esc_pulse_fn on_pulse,
             void *ctx)
{
  int i;
  memset(e, 0, sizeof *e);
  e->avr = avr;
  e->on_pulse = on_pulse;
  e->ctx = ctx;
  e->irq = avr_alloc_irq(&avr->irq_pool, 0, ESC_N, esc_irq_names);
  for (i = 0; i < ESC_N; ++i) {
    char port;
    int bit;
    avr_irq_t *src;
    avr_io_t *io, *tio;
    if (pil_parse_pin(pins[i], &port, &bit) != 0 || strlen(oc[i]) != 2 || oc[i][1] < 'A' || oc[i][1] > 'C')
      return -1;
    e->in[i].comp = oc[i][1] - 'A';
    src = avr_io_getirq(avr, AVR_IOCTL_TIMER_GETIRQ(oc[i][0]), TIMER_IRQ_OUT_COMP + e->in[i].comp);
    for (io = avr->io_port; io; io = io->next)
      if (io->kind && !strcmp(io->kind, "port") && ((avr_ioport_t *)io)->name == port) break;
    for (tio = avr->io_port; tio; tio = tio->next)
      if (tio->kind && !strcmp(tio->kind, "timer") && ((avr_timer_t *)tio)->name == oc[i][0]) break;
    if (!src || !io || !tio) return -1;
    e->in[i].owner = e;
    e->in[i].ch = i;
    e->in[i].timer = (avr_timer_t *)tio;
    e->in[i].ddr_addr = ((avr_ioport_t *)io)->r_ddr;
    e->in[i].ddr_mask = (uint8_t)(1u << bit);
    avr_connect_irq(src, e->irq + i);
    avr_irq_register_notify(e->irq + i, esc_edge, &e->in[i]);
    avr_register_io_write(avr, e->in[i].timer->comp[e->in[i].comp].r_ocr, esc_ocr_write, &e->in[i]);
  }
  return 0;
}
