/*
 * symquad PIL: the firmware ELF in simavr (ATmega2560) against the APM 2.6 board model,
 * closed through the plant.
 *
 *   pil_board CONFIG
 *
 * CONFIG (written by symquad.pil) has one "key value..." per line: see pil_config below.
 * The plant is plant_rk4 (CasADi C of symquad.sim.rk4_step_expr, the same function as the
 * compiled closed loop's); plant_truth (symquad.imu.truth_expr) gives the body rate and
 * specific force the MPU-6000 model (codegen/sim/sim_imu.c, unchanged) turns into its
 * registers at each sample instant, the plant advanced to it; plant_rest the specific force
 * of the vehicle at rest on its stand.  ESC
 * pulse widths are turned into rotor commands by the ESC's linear map (the inverse of
 * symquad.laws.allocation.esc_pulse_us) and through the first-order motor lag of
 * `simulate --compiled`.
 *
 * Until the release, the vehicle is held still at x0 (on a stand: the sensors see it at
 * rest, the rotors spin); then it flies.  The faults (ppm_stop_at_s, imu_dead_at_s) count
 * from the release.  Output on stdout, one record per line:
 *   serial T TEXT                  a line of UART0
 *   gesture_frame T                the sync ending the first PPM frame with the arming gesture
 *   arm_write T                    the first ESC compare write above the minimum after it
 *   arm T                          the first ESC pulse above the minimum
 *   switch T / release T           sticks to the flight values / the plant let go
 *   rec T x[13] omega[4] us[4]     the plant at every record instant after release
 *   ctl B D A O O1 O2 O3 O4        per burst read of 0x3B: its cycle B, the sample's D, the
 *                                  cycles awake since the previous burst A, the cycle
 *                                  of the last ESC compare-register write before it O, and
 *                                  of each ESC's own last write On (motor n; 0: none yet)
 *   p CH RISE WIDTH                every ESC pulse, in cycles
 *   lost C                         a sample overwritten before it was burst-read
 *   end CYCLES SAMPLES BURSTS LOST SPI_DIV_MIN PPM_FRAMES GYRO_FS ACCEL_FS IMU_STATUS WRITES
 *       REARMED DROPPED SERIAL     (ESC periods simavr re-armed / rising edges not at BOTTOM,
 *                                  bytes UART0 sent)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "avr_ioport.h"
#include "avr_timer.h"

#include "board.h"
#include "esc.h"
#include "sim_imu.h"
#include "mpu6000.h"
#include "ppm.h"
#include "serial.h"
#include "spi_clock.h"

#define CASADI_ARGS const double **arg, double **res, long long *iw, double *w, int mem
int plant_rk4(CASADI_ARGS);
int plant_truth(CASADI_ARGS);
int plant_rest(CASADI_ARGS);

#define N_PARAMS 11   /* len(symquad.compiled.PLANT_PARAMS): pil.plant_c checks it */
/* the CasADi functions' work sizes: symquad.pil.plant_c checks its functions fit */
#define PIL_PLANT_W 4096
#define PIL_PLANT_IW 64
#define MAX_SEG 20000
#define MAX_OCR 8
/* a pulse this much above the minimum is a command: the OC unit's pulse is OCR + 1 ticks
   (0.5 us) and simavr's edges land within a cycle or two */
#define ARM_MARGIN_US 2.0

typedef struct {
  double t;                       /* flight time (s after release) or absolute (s) */
  double us[PPM_MAX_CH];
} segment;

typedef struct pil {
  avr_t *avr;
  mpu6000 mpu;
  ppm rc;
  esc out;
  serial_log uart;
  spi_clock spi;
  sim_imu imu;
  double imu_p[SIM_IMU_N_PARAMS];
  unsigned long long imu_seed;
  int gyro_fs, accel_fs, imu_status;
  /* configuration */
  char elf[1024], mcu[32], ppm_pin[8], esc_pins[ESC_N][8], esc_oc[ESC_N][8];
  double esc_min_period;
  unsigned long f_cpu;
  double duration, h_max, tau, omega_max, pulse_min, pulse_max, record_T, frame_s;
  double who_am_i, imu_dead_at, ppm_stop_at, gesture_at, gesture_max, release_after;
  double p[N_PARAMS], x0[13], omega0;
  int n_ch, n_pre, n_flight, n_ocr;
  unsigned ocr[MAX_OCR];
  segment pre[MAX_SEG], flight[MAX_SEG];  /* before the switch (absolute t) / after (flight t) */
  /* state */
  double x[13], om[4], cmd[4], t_plant;
  int held, n_rec, bursts;
  avr_cycle_count_t law_write;
  double t_arm, t_switch, t_release, t_gesture_frame, t_arm_write;
  avr_cycle_count_t release_cycle, last_ocr_write, awake, end_cycle;
  avr_cycle_count_t ocr_write_cycle[ESC_N];   /* each ESC's last compare write */
  double flight_s;
  long long iw[PIL_PLANT_IW];
  double work[PIL_PLANT_W];
} pil;

static pil S;

avr_irq_t *pil_pin_irq(avr_t *avr, char port, int bit)
{
  return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
}

int pil_parse_pin(const char *name, char *port, int *bit)
{
  if (strlen(name) != 3 || name[0] != 'P' || name[1] < 'A' || name[1] > 'L' || name[2] < '0' ||
      name[2] > '7')
    return -1;
  *port = name[1];
  *bit = name[2] - '0';
  return 0;
}

/* -- plant --------------------------------------------------------------------------- */
static void plant_advance(pil *s, double t)
{
  while (s->t_plant < t - 1e-12) {
    const double dt = fmin(s->h_max, t - s->t_plant);
    const double lag = s->tau > 0 ? exp(-dt / s->tau) : 0.0;
    int i;
    for (i = 0; i < 4; ++i) s->om[i] = s->cmd[i] + (s->om[i] - s->cmd[i]) * lag;
    if (!s->held) {
      const double *arg[4] = {s->x, s->om, s->p, &dt};
      double xn[13];
      double *res[1] = {xn};
      plant_rk4(arg, res, s->iw, s->work, 0);
      memcpy(s->x, xn, sizeof xn);
    }
    s->t_plant += dt;
  }
}

static void release_now(pil *s, avr_cycle_count_t at);

static void imu_sample(void *ctx, double t, int gyro_fs, int accel_fs, uint8_t out[14])
{
  pil *s = ctx;
  double w_b[3] = {0.0, 0.0, 0.0}, f_b[3] = {0.0, 0.0, 0.0};
  sim_imu_raw raw;
  if (s->held && s->release_cycle && pil_cycles(s->avr, t) >= s->release_cycle)
    release_now(s, pil_cycles(s->avr, t));       /* at the sample's instant itself */
  plant_advance(s, t);
  {
    const double *arg[3] = {s->x, s->om, s->p};
    double *res[2] = {w_b, f_b};
    plant_truth(arg, res, s->iw, s->work, 0);
  }
  if (s->held) {                /* on the stand: at rest, the stand holds the weight */
    const double *arg[2] = {s->x, s->p};
    double *res[1] = {f_b};
    plant_rest(arg, res, s->iw, s->work, 0);
    w_b[0] = w_b[1] = w_b[2] = 0.0;
  }
  s->imu_status |= sim_imu_sample(&s->imu, w_b, f_b, &raw);
  s->gyro_fs = gyro_fs;
  s->accel_fs = accel_fs;
  sim_imu_raw_bytes(&raw, out);
}

/* -- ESC -> rotor command -------------------------------------------------------------- */
static void on_pulse(void *ctx, int ch, avr_cycle_count_t rise, avr_cycle_count_t width)
{
  pil *s = ctx;
  const double us = (double)width * 1e6 / (double)s->avr->frequency;
  const double u = fmin(fmax((us - s->pulse_min) / (s->pulse_max - s->pulse_min), 0.0), 1.0);
  /* the ESC takes the command at the falling edge, rise + width to the cycle (simavr runs the
   * timer's callback after the instruction that crossed it, a few cycles later) */
  plant_advance(s, pil_seconds(s->avr, rise + width));
  s->cmd[ch] = u * s->omega_max;
  printf("p %d %llu %llu\n", ch, (unsigned long long)rise, (unsigned long long)width);
  if (s->t_arm < 0 && us > s->pulse_min + ARM_MARGIN_US && s->gesture_at >= 0 &&
      pil_seconds(s->avr, rise) >= s->gesture_at) {
    s->t_arm = pil_seconds(s->avr, s->avr->cycle);
    printf("arm %.6f\n", s->t_arm);
  }
}

static avr_cycle_count_t release(avr_t *avr, avr_cycle_count_t when, void *param);

/* -- sticks ---------------------------------------------------------------------------- */
static const segment *seg_at(const segment *seg, int n, double t)
{
  int i;
  const segment *cur = &seg[0];
  for (i = 1; i < n; ++i)
    if (seg[i].t <= t) cur = &seg[i];
  return cur;
}

static void sticks(void *ctx, double t, double us[PPM_MAX_CH])
{
  pil *s = ctx;
  if (s->t_switch < 0 && s->gesture_at >= 0 &&
      (s->t_arm >= 0 || t >= s->gesture_at + s->gesture_max)) {
    s->t_switch = t;
    /* the hand lets go release_after_s later, at the MPU-6000's next sample instant (just
     * before the sample: t = 0 of the flight is a sample instant, as in `simulate`); should no
     * sample come within a record period, then */
    s->release_cycle = pil_cycles(s->avr, t + s->release_after);
    s->t_release = pil_seconds(s->avr, s->release_cycle);   /* until the release itself */
    printf("switch %.6f\nswitch_cycle %llu\n", t, (unsigned long long)s->avr->cycle);
    avr_cycle_timer_register(s->avr, s->release_cycle + pil_cycles(s->avr, s->record_T) - s->avr->cycle,
                             release, s);
  }
  if (s->t_switch < 0 || s->n_flight == 0)
    memcpy(us, seg_at(s->pre, s->n_pre, t)->us, sizeof(double) * PPM_MAX_CH);
  else
    memcpy(us, seg_at(s->flight, s->n_flight, t - s->t_release)->us, sizeof(double) * PPM_MAX_CH);
}

/* -- timing ---------------------------------------------------------------------------- */
static void on_burst(void *ctx, avr_cycle_count_t when)
{
  pil *s = ctx;
  /* the MPU-6000 samples up to the firmware's first burst read (its start-up's unread ones
   * included, at the chip's rate before the configuration) */
  if (!s->bursts++) printf("samples_at_first_burst %llu\n", (unsigned long long)s->mpu.samples);
  printf("ctl %llu %llu %llu %llu %llu %llu %llu %llu\n", (unsigned long long)when,
         (unsigned long long)s->mpu.latch_at, (unsigned long long)s->awake,
         (unsigned long long)s->last_ocr_write, (unsigned long long)s->ocr_write_cycle[0],
         (unsigned long long)s->ocr_write_cycle[1], (unsigned long long)s->ocr_write_cycle[2],
         (unsigned long long)s->ocr_write_cycle[3]);
  s->awake = 0;
}

static void on_lost(void *ctx, avr_cycle_count_t when)
{
  (void)ctx;
  printf("lost %llu\n", (unsigned long long)when);
}

/* a write of an ESC's compare register (low byte: the 16-bit write's second) */
static void ocr_write(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
  pil *s = param;
  int i;
  (void)v;
  s->last_ocr_write = avr->cycle;
  for (i = 0; i < s->n_ocr && i < ESC_N; ++i) {
    if (s->ocr[i] != addr) continue;
    s->ocr_write_cycle[i] = avr->cycle;
    if (s->t_gesture_frame >= 0 && s->t_arm_write < 0) {
      const unsigned ocr = avr->data[addr] | ((unsigned)avr->data[addr + 1] << 8);
      const double us = (ocr + 1.0) * s->out.in[i].timer->cs_div_value * 1e6 / (double)avr->frequency;
      if (us > s->pulse_min + ARM_MARGIN_US) {
        s->t_arm_write = pil_seconds(avr, avr->cycle);
        printf("arm_write %.6f\n", s->t_arm_write);
      }
      if (!s->law_write && us != s->pulse_min) {   /* the law's first command (whole us) */
        s->law_write = avr->cycle;
        printf("law_write_cycle %llu\n", (unsigned long long)avr->cycle);
      }
    }
  }
}

static void on_frame(void *ctx, avr_cycle_count_t start, avr_cycle_count_t when)
{
  pil *s = ctx;
  (void)when;
  /* a decoder has the frame at the sync: the next frame's first rising edge */
  if (s->t_gesture_frame < 0 && s->gesture_at >= 0 && pil_seconds(s->avr, start) >= s->gesture_at) {
    s->t_gesture_frame = pil_seconds(s->avr, start) + s->frame_s;
    printf("gesture_frame %.6f\n", s->t_gesture_frame);
  }
}

static void record_now(pil *s)
{
  int i;
  plant_advance(s, s->t_release + s->n_rec * s->record_T);
  printf("rec %.9f", s->n_rec * s->record_T);
  for (i = 0; i < 13; ++i) printf(" %.17g", s->x[i]);
  for (i = 0; i < 4; ++i) printf(" %.9g", s->om[i]);
  for (i = 0; i < 4; ++i) printf(" %.4f", s->out.width_us[i]);
  printf("\n");
  ++s->n_rec;
}

/* the record instants t_release + k record_T, k = 0, 1, ... */
static avr_cycle_count_t record(avr_t *avr, avr_cycle_count_t when, void *param)
{
  pil *s = param;
  (void)when;
  record_now(s);
  return s->release_cycle + pil_cycles(avr, s->n_rec * s->record_T);
}

static avr_cycle_count_t release(avr_t *avr, avr_cycle_count_t when, void *param)
{
  (void)avr;
  if (((pil *)param)->held) release_now(param, when);
  return 0;
}

/* the vehicle let go now: the flight's t = 0 */
static void release_now(pil *s, avr_cycle_count_t at)
{
  avr_t *avr = s->avr;
  s->release_cycle = at;
  s->t_release = pil_seconds(avr, s->release_cycle);
  plant_advance(s, s->t_release);
  s->held = 0;
  printf("release %.6f\nrelease_cycle %llu\n", s->t_release, (unsigned long long)s->release_cycle);
  /* the run ends flight_s after the release; the faults' times count from it */
  if (s->flight_s > 0) s->end_cycle = s->release_cycle + pil_cycles(avr, s->flight_s) + 1;
  if (s->ppm_stop_at >= 0) s->rc.stop_at = s->release_cycle + pil_cycles(avr, s->ppm_stop_at) + 1;
  if (s->imu_dead_at >= 0) s->mpu.dead_from = s->release_cycle + pil_cycles(avr, s->imu_dead_at) + 1;
  record_now(s);
  avr_cycle_timer_register(avr, pil_cycles(avr, s->record_T), record, s);
}

static void no_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
  (void)avr;
  (void)how_long;
}

/* -- configuration --------------------------------------------------------------------- */
static int nums(char *rest, double *out, int n)
{
  int i;
  char *end;
  for (i = 0; i < n; ++i) {
    out[i] = strtod(rest, &end);
    if (end == rest) return -1;
    rest = end;
  }
  return 0;
}

static int pil_config(pil *s, const char *path)
{
  FILE *f = fopen(path, "r");
  char line[4096];
  int lineno = 0;
  if (!f) {
    fprintf(stderr, "pil_board: cannot read %s\n", path);
    return -1;
  }
  s->gesture_at = -1;
  s->imu_dead_at = s->ppm_stop_at = -1;
  s->who_am_i = 0x68;
  while (fgets(line, sizeof line, f)) {
    char key[64], *rest;
    int bad = 0, k;
    ++lineno;
    if (line[0] == '#' || line[0] == '\n') continue;
    if (sscanf(line, "%63s", key) != 1) continue;
    rest = line + strlen(key);
    while (*rest == ' ') ++rest;
    if (!strcmp(key, "elf")) {
      bad = sscanf(rest, "%1023s", s->elf) != 1;
    } else if (!strcmp(key, "mcu")) {
      bad = sscanf(rest, "%31s", s->mcu) != 1;
    } else if (!strcmp(key, "f_cpu")) {
      s->f_cpu = strtoul(rest, 0, 0);
    } else if (!strcmp(key, "duration_s")) bad = nums(rest, &s->duration, 1);
    else if (!strcmp(key, "plant_h_s")) bad = nums(rest, &s->h_max, 1);
    else if (!strcmp(key, "flight_s")) bad = nums(rest, &s->flight_s, 1);
    else if (!strcmp(key, "motor_tau_s")) bad = nums(rest, &s->tau, 1);
    else if (!strcmp(key, "omega_max")) bad = nums(rest, &s->omega_max, 1);
    else if (!strcmp(key, "omega0")) bad = nums(rest, &s->omega0, 1);
    else if (!strcmp(key, "esc_pulse_us")) {
      double v[2];
      bad = nums(rest, v, 2);
      s->pulse_min = v[0];
      s->pulse_max = v[1];
    } else if (!strcmp(key, "record_T_s")) bad = nums(rest, &s->record_T, 1);
    else if (!strcmp(key, "who_am_i")) bad = nums(rest, &s->who_am_i, 1);
    else if (!strcmp(key, "imu_dead_at_s")) bad = nums(rest, &s->imu_dead_at, 1);
    else if (!strcmp(key, "ppm_stop_at_s")) bad = nums(rest, &s->ppm_stop_at, 1);
    else if (!strcmp(key, "gesture_at_s")) bad = nums(rest, &s->gesture_at, 1);
    else if (!strcmp(key, "gesture_max_s")) bad = nums(rest, &s->gesture_max, 1);
    else if (!strcmp(key, "release_after_s")) bad = nums(rest, &s->release_after, 1);
    else if (!strcmp(key, "ppm_frame_s")) bad = nums(rest, &s->frame_s, 1);
    else if (!strcmp(key, "ppm_channels")) s->n_ch = atoi(rest);
    else if (!strcmp(key, "ppm_pin")) bad = sscanf(rest, "%7s", s->ppm_pin) != 1;
    else if (!strcmp(key, "esc_pins")) {
      bad = sscanf(rest, "%7s %7s %7s %7s", s->esc_pins[0], s->esc_pins[1], s->esc_pins[2],
                   s->esc_pins[3]) != 4;
    } else if (!strcmp(key, "esc_oc")) {
      bad = sscanf(rest, "%7s %7s %7s %7s", s->esc_oc[0], s->esc_oc[1], s->esc_oc[2], s->esc_oc[3]) != 4;
    } else if (!strcmp(key, "esc_ocr")) {
      char *end;
      for (k = 0; k < MAX_OCR; ++k) {
        unsigned long a = strtoul(rest, &end, 0);
        if (end == rest) break;
        s->ocr[k] = (unsigned)a;
        rest = end;
      }
      s->n_ocr = k;
    } else if (!strcmp(key, "plant_params")) bad = nums(rest, s->p, N_PARAMS);
    else if (!strcmp(key, "x0")) bad = nums(rest, s->x0, 13);
    else if (!strcmp(key, "imu_params")) bad = nums(rest, s->imu_p, SIM_IMU_N_PARAMS);
    else if (!strcmp(key, "imu_seed")) s->imu_seed = strtoull(rest, 0, 0);
    else if (!strcmp(key, "pre") || !strcmp(key, "flight")) {
      segment *seg = key[0] == 'p' ? &s->pre[s->n_pre] : &s->flight[s->n_flight];
      if ((key[0] == 'p' ? s->n_pre : s->n_flight) >= MAX_SEG || s->n_ch < 1) bad = 1;
      else {
        memset(seg, 0, sizeof *seg);
        bad = nums(rest, &seg->t, 1 + s->n_ch);
        if (!bad) {
          if (key[0] == 'p') ++s->n_pre;
          else ++s->n_flight;
        }
      }
    } else {
      fprintf(stderr, "pil_board: %s:%d: unknown key %s\n", path, lineno, key);
      fclose(f);
      return -1;
    }
    if (bad) {
      fprintf(stderr, "pil_board: %s:%d: bad value for %s\n", path, lineno, key);
      fclose(f);
      return -1;
    }
  }
  fclose(f);
  if (!s->elf[0] || !s->mcu[0] || !s->f_cpu || !(s->duration > 0) || !(s->h_max > 0) ||
      !(s->record_T > 0) || s->n_pre < 1 || !s->ppm_pin[0] || !s->esc_pins[3][0] ||
      !s->esc_oc[3][0] || !(s->pulse_max > s->pulse_min) || !(s->omega_max > 0)) {
    fprintf(stderr, "pil_board: %s: incomplete configuration\n", path);
    return -1;
  }
  return 0;
}

int main(int argc, char **argv)
{
  pil *s = &S;
  elf_firmware_t fw;
  avr_t *avr;
  int state = cpu_Running, i;
  char port;
  int bit;
  if (argc != 2) {
    fprintf(stderr, "usage: %s CONFIG\n", argv[0]);
    return 2;
  }
  if (pil_config(s, argv[1]) != 0) return 2;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(s->elf, &fw) != 0) {
    fprintf(stderr, "pil_board: cannot read %s\n", s->elf);
    return 2;
  }
  avr = avr_make_mcu_by_name(s->mcu);
  if (!avr) {
    fprintf(stderr, "pil_board: simavr has no %s\n", s->mcu);
    return 2;
  }
  avr_init(avr);
  avr->frequency = s->f_cpu;
  avr->log = 0;
  avr->sleep = no_sleep;          /* simulated time, not wall time: no usleep while idle */
  avr_load_firmware(avr, &fw);
  s->avr = avr;
  memcpy(s->x, s->x0, sizeof s->x);
  for (i = 0; i < 4; ++i) s->om[i] = s->cmd[i] = s->omega0;
  s->held = 1;
  s->t_arm = s->t_switch = s->t_release = s->t_gesture_frame = s->t_arm_write = -1;
  if (sim_imu_init(&s->imu, s->imu_p, s->imu_seed) != 0) {
    fprintf(stderr, "pil_board: %s: imu_params are not a usable IMU model\n", argv[1]);
    return 2;
  }
  if (spi_clock_install(&s->spi, avr) != 0) {
    fprintf(stderr, "pil_board: the SPI module is not simavr 1.6's\n");
    return 2;
  }
  if (mpu6000_init(&s->mpu, avr, (uint8_t)s->who_am_i, -1.0, imu_sample, s) != 0) {
    fprintf(stderr, "pil_board: the MPU-6000 model cannot attach to the SPI bus, PB0 and PE6\n");
    return 2;
  }
  if (pil_parse_pin(s->ppm_pin, &port, &bit) != 0 ||
      ppm_init(&s->rc, avr, port, bit, s->n_ch, s->frame_s, -1.0, sticks, s) != 0) {
    fprintf(stderr, "pil_board: the PPM train cannot drive %s with %d channels in %g s frames\n",
            s->ppm_pin, s->n_ch, s->frame_s);
    return 2;
  }
  if (esc_init(&s->out, avr, s->esc_pins, s->esc_oc, on_pulse, s) != 0) {
    fprintf(stderr, "pil_board: bad ESC pins %s %s %s %s or compare units %s %s %s %s\n",
            s->esc_pins[0], s->esc_pins[1], s->esc_pins[2], s->esc_pins[3], s->esc_oc[0],
            s->esc_oc[1], s->esc_oc[2], s->esc_oc[3]);
    return 2;
  }
  if (serial_init(&s->uart, avr, '0', stdout) != 0) {
    fprintf(stderr, "pil_board: no UART0 on %s\n", s->mcu);
    return 2;
  }
  s->mpu.on_burst = on_burst;
  s->mpu.on_lost = on_lost;
  s->rc.on_frame = on_frame;
  for (i = 0; i < s->n_ocr; ++i) avr_register_io_write(avr, (avr_io_addr_t)s->ocr[i], ocr_write, s);
  if (s->gesture_at < 0) {        /* no gesture: fly from t = 0 */
    s->t_switch = s->t_release = 0;
    s->release_cycle = 1;
    avr_cycle_timer_register(avr, 1, release, s);
  }
  s->end_cycle = pil_cycles(avr, s->duration);
  while (avr->cycle < s->end_cycle && state != cpu_Done && state != cpu_Crashed) {
    const avr_cycle_count_t c0 = avr->cycle;
    const int was = avr->state;
    state = avr_run(avr);
    if (was != cpu_Sleeping) s->awake += avr->cycle - c0;
  }
  serial_flush(&s->uart);
  if (state == cpu_Crashed) {
    fprintf(stderr, "pil_board: the firmware crashed at pc 0x%x, t = %.6f s\n", (unsigned)avr->pc,
            pil_seconds(avr, avr->cycle));
    return 4;
  }
  printf("end %llu %llu %llu %llu %u %llu %d %d %d %llu %llu %llu %llu\n", (unsigned long long)avr->cycle,
         s->mpu.samples, s->mpu.bursts, s->mpu.lost, s->spi.divider_min, s->rc.frames, s->gyro_fs,
         s->accel_fs, s->imu_status, s->mpu.config_writes,
         s->out.rearmed[0] + s->out.rearmed[1] + s->out.rearmed[2] + s->out.rearmed[3],
         s->out.dropped[0] + s->out.dropped[1] + s->out.dropped[2] + s->out.dropped[3],
         s->uart.bytes);
  return 0;
}
