/* Host test of the generated firmware's bad-input behaviour (issue 3, section 5).
 * For each law: one valid step, then every kind of bad input; each must return its error
 * bit, write the last valid command (finite) and leave the controller state untouched. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "symquad.h"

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

#define LAW_TEST(law)                                                                  \
  do {                                                                                \
    symquad_##law##_state s, saved;                                                   \
    symquad_meas m;                                                                   \
    symquad_ref r;                                                                    \
    float omega[4], last[4];                                                          \
    int st, k, i;                                                                     \
    symquad_##law##_init(&s);                                                         \
    good_inputs(&m, &r);                                                              \
    st = symquad_##law##_step(&s, &m, &r, SYMQUAD_CONTROL_DT, omega);                 \
    CHECK(!SYMQUAD_IS_ERROR(st), #law " valid step returned %d", st);                 \
    CHECK(s.steps == 1, #law " steps counter");                                       \
    memcpy(last, omega, sizeof last);                                                 \
    for (k = 0; k < 11; ++k) {                                                        \
      int want;                                                                       \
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
      default: r.thrust = INFINITY; want = SYMQUAD_ERR_THRUST; break;                 \
      }                                                                               \
      memcpy(&saved, &s, sizeof s);                                                   \
      st = symquad_##law##_step(&s, &m, &r, dt, omega);                               \
      if (want > 0) CHECK(st & want, #law " case %d: status %d lacks %d", k, st, want); \
      CHECK(SYMQUAD_IS_ERROR(st), #law " case %d: accepted (status %d)", k, st);       \
      CHECK(memcmp(&saved, &s, sizeof s) == 0, #law " case %d: state changed", k);     \
      for (i = 0; i < 4; ++i) {                                                       \
        CHECK(isfinite(omega[i]), #law " case %d: non-finite command", k);            \
        CHECK(omega[i] == last[i], #law " case %d: command is not the last valid one", k); \
      }                                                                               \
    }                                                                                 \
    printf("%s ok\n", #law);                                                          \
  } while (0)

int main(void)
{
  symquad_bs_quat_state fresh;
  symquad_meas m;
  symquad_ref r;
  float omega[4] = {1.0f, 1.0f, 1.0f, 1.0f};
  int st, i;
  LAW_TEST(bs_euler);
  LAW_TEST(afibs_euler);
  LAW_TEST(bs_quat);
  LAW_TEST(afbs_quat);
  /* before any valid step the safe command is all rotors stopped */
  symquad_bs_quat_init(&fresh);
  good_inputs(&m, &r);
  m.omega[0] = NAN;
  st = symquad_bs_quat_step(&fresh, &m, &r, SYMQUAD_CONTROL_DT, omega);
  CHECK(st == SYMQUAD_ERR_MEAS, "fresh: status %d", st);
  for (i = 0; i < 4; ++i) CHECK(omega[i] == 0.0f, "fresh: command %d not zero", i);
  printf("%d failures\n", failures);
  return failures != 0;
}
