/* Host test of the generated firmware's bad-input behaviour (README "Bad input", issue 10).
 * For each law: one valid step, then every kind of bad input; each must return its error
 * bit, write the safe command (every rotor at sqrt(U1 / 4b), or the collective of the last
 * valid command when the thrust itself is bad) and leave the controller state untouched.
 * Then the defects of issue 10: gimbal lock, NaN in omega_last and in the adaptive state,
 * NaN through the ESC mapping and the collective thrust. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "symquad.h"
#include "symquad_internal.h"

static int failures;

#define CHECK(cond, ...) do { if (!(cond)) { printf("FAIL " __VA_ARGS__); printf("\n"); ++failures; } } while (0)

static void good_inputs(symquad_meas *m, symquad_ref *r)
{
  memset(m, 0, sizeof *m);
  memset(r, 0, sizeof *r);
  m->q[0] = 0.995f; m->q[1] = 0.0998f; m->q[2] = 0.0f; m->q[3] = 0.0f;  /* ~0.2 rad roll */
  m->omega[0] = 0.1f; m->omega[1] = -0.2f; m->omega[2] = 0.05f;
  r->q[0] = 1.0f;
  r->thrust = SYMQUAD_MASS * SYMQUAD_G;
}

static float hover_speed(float thrust) { return sqrtf(thrust * (0.25f / SYMQUAD_B)); }

static float collective_speed(const float w[4])
{
  return sqrtf((w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]) * 0.25f);
}

#define NEAR(a, b) (fabsf((a) - (b)) <= 1e-3f * (1.0f + fabsf(b)))

#define LAW_TEST(law, is_euler)                                                           \
  do {                                                                                \
    symquad_##law##_state s, saved, fresh;                                            \
    symquad_meas m;                                                                   \
    symquad_ref r;                                                                    \
    float omega[4], last[4];                                                          \
    int st, k, i;                                                                     \
    memset(&s, 0, sizeof s);              /* padding too: the state is compared whole */ \
    memset(&fresh, 0, sizeof fresh);                                                  \
    symquad_##law##_init(&s);                                                         \
    symquad_##law##_init(&fresh);                                                     \
    good_inputs(&m, &r);                                                              \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(!SYMQUAD_IS_ERROR(st), #law " valid step returned %d", st);                 \
    CHECK(s.steps == 1, #law " steps counter");                                       \
    memcpy(last, omega, sizeof last);                                                 \
    for (k = 0; k < 13; ++k) {                                                        \
      int want;                                                                       \
      float safe;                                                                     \
      good_inputs(&m, &r);                                                            \
      float dt = SYMQUAD_CONTROL_DT;                                                  \
      switch (k) {                                                                    \
      case 0: m.omega[1] = NAN; want = SYMQUAD_ERR_MEAS; break;                       \
      case 1: m.q[2] = INFINITY; want = SYMQUAD_ERR_MEAS; break;                      \
      case 2: m.omega[2] = 100.0f; want = SYMQUAD_ERR_MEAS; break;                    \
      case 3: m.q[0] = 2.0f; want = SYMQUAD_ERR_QUAT; break;                          \
      case 4: r.euler[0] = 2.0f; r.q[0] = 2.0f; want = -1; break;                      \
      case 5: r.euler_rate[2] = NAN; r.omega[2] = NAN; want = SYMQUAD_ERR_REF; break;  \
      case 6: dt = 0.0f; want = SYMQUAD_ERR_DT; break;                                \
      case 7: dt = -0.01f; want = SYMQUAD_ERR_DT; break;                              \
      case 8: dt = NAN; want = SYMQUAD_ERR_DT; break;                                 \
      case 9: r.thrust = -1.0f; want = SYMQUAD_ERR_THRUST; break;                     \
      case 10: r.thrust = -NAN; want = SYMQUAD_ERR_THRUST; break;                     \
      case 11: m.q[0] = 0.5f; m.q[1] = 0.5f; m.q[2] = -0.5f; m.q[3] = 0.5f;          \
               want = is_euler ? SYMQUAD_ERR_PITCH : 0; break;   /* theta = +90 deg */ \
      default: r.thrust = INFINITY; want = SYMQUAD_ERR_THRUST; break;                 \
      }                                                                               \
      memcpy(&saved, &s, sizeof s);                                                   \
      st = symquad_##law##_step(&s, &m, &r, dt, omega);                               \
      if (want == 0) {                                                                \
        /* the quaternion laws have no singularity at 90 deg pitch: a command */      \
        CHECK(!SYMQUAD_IS_ERROR(st), #law " case %d: rejected (status %d)", k, st);   \
        memcpy(&s, &saved, sizeof s);                                                 \
        continue;                                                                     \
      }                                                                               \
      if (want > 0) CHECK(st & want, #law " case %d: status %d lacks %d", k, st, want); \
      CHECK(SYMQUAD_IS_ERROR(st), #law " case %d: accepted (status %d)", k, st);       \
      CHECK(memcmp(&saved, &s, sizeof s) == 0, #law " case %d: state changed", k);     \
      safe = (st & SYMQUAD_ERR_THRUST) ? collective_speed(last) : hover_speed(r.thrust); \
      for (i = 0; i < 4; ++i) {                                                       \
        CHECK(isfinite(omega[i]), #law " case %d: non-finite command", k);            \
        CHECK(NEAR(omega[i], safe), #law " case %d: command %g is not the safe %g", k, \
              (double)omega[i], (double)safe);                                       \
      }                                                                               \
    }                                                                                 \
    /* a corrupt omega_last: reset, flagged, never a valid-looking command */         \
    good_inputs(&m, &r);                                                              \
    s.omega_last[0] = NAN;                                                            \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(st == SYMQUAD_ERR_STATE, #law " omega_last NaN: status %d", st);            \
    CHECK(memcmp(&s, &fresh, sizeof s) == 0, #law " omega_last NaN: state not reset"); \
    for (i = 0; i < 4; ++i) CHECK(NEAR(omega[i], hover_speed(r.thrust)), #law " omega_last NaN: command"); \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(!SYMQUAD_IS_ERROR(st), #law " after the reset: status %d", st);             \
    s.omega_last[2] = -1.0f;                                                          \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(st == SYMQUAD_ERR_STATE, #law " omega_last < 0: status %d", st);            \
    printf("%s ok\n", #law);                                                          \
  } while (0)

#define STATE_TEST(law, idx, value)                                                    \
  do {                                                                                \
    symquad_##law##_state s, fresh;                                                   \
    symquad_meas m;                                                                   \
    symquad_ref r;                                                                    \
    float omega[4];                                                                   \
    int st, n;                                                                        \
    memset(&s, 0, sizeof s);                                                          \
    memset(&fresh, 0, sizeof fresh);                                                  \
    symquad_##law##_init(&fresh);                                                     \
    good_inputs(&m, &r);                                                              \
    symquad_##law##_init(&s);                                                         \
    s.x[idx] = (value);                                                               \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(st == SYMQUAD_ERR_STATE, #law " x[%d] = %g: status %d", idx, (double)(value), st); \
    CHECK(memcmp(&s, &fresh, sizeof s) == 0, #law " x[%d]: state not reset", idx);     \
    for (n = 0; n < 100; ++n) {           /* recovered: valid steps from here on */    \
      st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);               \
      CHECK(!SYMQUAD_IS_ERROR(st), #law " x[%d]: step %d after the reset: %d", idx, n, st); \
    }                                                                                 \
  } while (0)

int main(void)
{
  symquad_bs_quat_state fresh;
  symquad_meas m;
  symquad_ref r;
  float omega[4] = {1.0f, 1.0f, 1.0f, 1.0f}, q[4];
  uint16_t pulse[4];
  uint8_t bad;
  int st, i;
  /* the kernels' clamps propagate a NaN of either sign (issue 10: they laundered it) */
  {
    const float nans[2] = {NAN, -NAN};
    for (i = 0; i < 2; ++i) {
      CHECK(isnan(symquad_min_c(nans[i], 1.0f)), "min_c(%d NaN) is a number", i);
      CHECK(isnan(symquad_max_c(nans[i], 0.0f)), "max_c(%d NaN) is a number", i);
      CHECK(isnan(symquad_fmin(nans[i], -1.0f)) && isnan(symquad_fmin(-1.0f, nans[i])), "fmin NaN %d", i);
      CHECK(isnan(symquad_fmax(nans[i], -1.0f)) && isnan(symquad_fmax(-1.0f, nans[i])), "fmax NaN %d", i);
    }
    CHECK(symquad_min_c(-3.0f, 1.0f) == -3.0f && symquad_min_c(3.0f, 1.0f) == 1.0f, "min_c values");
    CHECK(symquad_max_c(-3.0f, 0.0f) == 0.0f && symquad_max_c(3.0f, 0.0f) == 3.0f, "max_c values");
    CHECK(symquad_fmin(-3.0f, -1.0f) == -3.0f && symquad_fmax(-3.0f, -1.0f) == -1.0f, "fmin/fmax negative");
    CHECK(symquad_fmin(2.0f, -INFINITY) == -INFINITY && symquad_fmax(2.0f, INFINITY) == INFINITY, "inf");
    CHECK(symquad_fmax(-0.5f, 0.25f) == 0.25f && symquad_fmin(-0.5f, 0.25f) == -0.5f, "mixed signs");
  }
  LAW_TEST(bs_euler, 1);
  LAW_TEST(afibs_euler, 1);
  LAW_TEST(bs_quat, 0);
  LAW_TEST(afbs_quat, 0);
  STATE_TEST(afibs_euler, 32, NAN);          /* xi_psi */
  STATE_TEST(afibs_euler, 4, INFINITY);      /* a rule centre */
  STATE_TEST(afibs_euler, 31, -0.01f);       /* xi_theta below its projection bound */
  STATE_TEST(afibs_euler, 0, 1e30f);         /* integral e_a */
  STATE_TEST(afbs_quat, 29, -NAN);
  STATE_TEST(afbs_quat, 0, 1e30f);
  /* the rule centres' common scale (x[n_state]) outside [1/2, 1], and a centre beyond the
   * projection bound at scale 1 */
  STATE_TEST(afbs_quat, 30, 0.49f);
  STATE_TEST(afbs_quat, 30, 1.0001f);
  STATE_TEST(afbs_quat, 30, NAN);
  STATE_TEST(afibs_euler, 33, -0.75f);
  STATE_TEST(afbs_quat, 5, 50.001f);
  /* before any valid step, with a bad thrust, the safe command is all rotors stopped */
  symquad_bs_quat_init(&fresh);
  good_inputs(&m, &r);
  r.thrust = NAN;
  st = symquad_bs_quat_step(&fresh, &m, &r, SYMQUAD_CONTROL_DT, omega);
  CHECK(st == SYMQUAD_ERR_THRUST, "fresh: status %d", st);
  for (i = 0; i < 4; ++i) CHECK(omega[i] == 0.0f, "fresh: command %d not zero", i);
  /* ESC mapping: a NaN or infinite speed gives the stop pulse and is reported */
  omega[0] = NAN; omega[1] = -NAN; omega[2] = INFINITY; omega[3] = 0.5f * SYMQUAD_OMEGA_MAX;
  bad = symquad_esc_pulses(omega, pulse);
  CHECK(bad == 7, "esc: mask %u", (unsigned)bad);
  for (i = 0; i < 3; ++i) CHECK(pulse[i] == SYMQUAD_ESC_PULSE_MIN_US, "esc: pulse %d = %u", i, (unsigned)pulse[i]);
  CHECK(pulse[3] == (SYMQUAD_ESC_PULSE_MIN_US + SYMQUAD_ESC_PULSE_MAX_US) / 2, "esc: mid pulse %u", (unsigned)pulse[3]);
  omega[0] = omega[1] = omega[2] = -5.0f; omega[3] = 2.0f * SYMQUAD_OMEGA_MAX;
  CHECK(symquad_esc_pulses(omega, pulse) == 0, "esc: finite speeds reported");
  CHECK(pulse[0] == SYMQUAD_ESC_PULSE_MIN_US && pulse[3] == SYMQUAD_ESC_PULSE_MAX_US, "esc: clamps");
  /* collective thrust: a NaN (either sign) or infinity in q is not a finite thrust */
  q[0] = 1.0f; q[1] = -NAN; q[2] = 0.0f; q[3] = 0.0f;
  CHECK(isnan(symquad_collective_thrust(q)), "thrust of -NaN q is finite");
  q[1] = NAN;
  CHECK(isnan(symquad_collective_thrust(q)), "thrust of NaN q is finite");
  q[1] = INFINITY;
  CHECK(isnan(symquad_collective_thrust(q)), "thrust of infinite q is finite");
  q[1] = 0.0f;
  CHECK(NEAR(symquad_collective_thrust(q), SYMQUAD_MASS * SYMQUAD_G), "level thrust");
  printf("%d failures\n", failures);
  return failures != 0;
}
