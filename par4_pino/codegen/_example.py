"""The example program of the exported model library's README (``par4 codegen``).

A complete ``main.c`` for the robot's function set: forward kinematics (``fk_guess``, then
``fk_newton`` until its rod-length error is below 1e-12 m, at most 12 calls, as
:meth:`par4_pino.robot.Robot.forward_kinematics` does), inverse kinematics back, and the
simplified model's inverse dynamics and mass matrix at that state. ``tests/codegen/test_codegen.py``
cuts it out of the README, compiles it against the exported library and compares its output
with Python.
"""

from __future__ import annotations

from string import Template

#: Functions the example calls (without the library prefix).
EXAMPLE_FUNCTIONS = ("fk_guess", "fk_newton", "ik", "inverse_dynamics", "mass_matrix")
#: Lines around the program in the README (the test cuts it out between them).
BEGIN, END = "----- begin main.c -----", "----- end main.c -----"

_MAIN_C = Template(
    r"""/* Forward kinematics, inverse kinematics and inverse dynamics with lib${name}.
   Build:  sh build.sh && cc -O2 main.c -I. lib${name}.a -lm -o main && ./main */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "${name}.h"

typedef int (*fn_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

/* Call F with inputs in[0..n_in-1] and outputs out[0..n_out-1] (each a dense column-major
   array), following the protocol above: work sizes, work arrays, checkout, release. */
static int call(fn_t f, work_t work, int (*checkout)(void), void (*release)(int),
                void (*incref)(void), void (*decref)(void), casadi_int n_in,
                const casadi_real** in, casadi_int n_out, casadi_real** out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  int flag, mem;
  if (work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  const casadi_real** arg = calloc(sz_arg + 1, sizeof *arg);
  casadi_real** res = calloc(sz_res + 1, sizeof *res);
  casadi_int* iw = malloc(sizeof *iw * (sz_iw + 1));
  casadi_real* w = malloc(sizeof *w * (sz_w + 1));
  if (!arg || !res || !iw || !w) return 1;
  for (i = 0; i < n_in; i++) arg[i] = in[i];
  for (i = 0; i < n_out; i++) res[i] = out[i];
  incref();
  mem = checkout();
  flag = f(arg, res, iw, w, mem);
  release(mem);
  decref();
  free(arg); free(res); free(iw); free(w);
  return flag;
}

#define CALL(F, IN, OUT)                                                         \
  call(${name}_##F, ${name}_##F##_work, ${name}_##F##_checkout,                  \
       ${name}_##F##_release, ${name}_##F##_incref, ${name}_##F##_decref,        \
       ${name}_##F##_n_in(), IN, ${name}_##F##_n_out(), OUT)

static void show(const char* label, const casadi_real* x, int n) {
  int i;
  printf("%s", label);
  for (i = 0; i < n; i++) printf(" %.17g", x[i]);
  printf("\n");
}

int main(void) {
  /* joint angles [rad], rates [rad/s], accelerations [rad/s^2] */
  const casadi_real theta[4] = {1.8, 1.2, -1.35, -1.95};
  const casadi_real dtheta[4] = {0.5, -1.0, 1.5, -2.0};
  const casadi_real ddtheta[4] = {10.0, -20.0, 30.0, -40.0};
  casadi_real chi[4], chi_next[4], err = INFINITY, theta_ik[4], margin[4];
  casadi_real tau[4], M[16];
  int calls, k;

  /* forward kinematics: a starting pose, then Newton (4 steps per call) until the
     rod-length error [m] is below 1e-12 */
  {
    const casadi_real* in[1] = {theta};
    casadi_real* out[1] = {chi};
    if (CALL(fk_guess, in, out)) return 1;
  }
  for (calls = 1; calls <= 12 && !(err < 1e-12); calls++) {
    const casadi_real* in[2] = {chi, theta};
    casadi_real* out[2] = {chi_next, &err};
    if (CALL(fk_newton, in, out)) return 1;
    for (k = 0; k < 4; k++) chi[k] = chi_next[k];
  }
  if (!(err < 1e-12)) {
    fprintf(stderr, "forward kinematics did not converge (error %g m)\n", err);
    return 1;
  }
  printf("fk_newton calls %d err %.3g\n", calls - 1, err);
  show("chi", chi, 4); /* x, y, z [m], phi [rad] */

  /* inverse kinematics back: theta again; margin >= 0 means every limb reaches */
  {
    const casadi_real* in[1] = {chi};
    casadi_real* out[2] = {theta_ik, margin};
    if (CALL(ik, in, out)) return 1;
  }
  show("theta_ik", theta_ik, 4);
  show("margin", margin, 4);

  /* the simplified model at (chi, theta, dtheta, ddtheta): tau [N m], M [kg m^2] */
  {
    const casadi_real* in[4] = {chi, theta, dtheta, ddtheta};
    casadi_real* out[1] = {tau};
    if (CALL(inverse_dynamics, in, out)) return 1;
  }
  {
    const casadi_real* in[2] = {chi, theta};
    casadi_real* out[1] = {M};
    if (CALL(mass_matrix, in, out)) return 1;
  }
  show("tau", tau, 4);
  show("M", M, 16); /* column-major 4x4 */
  return 0;
}
"""
)

#: The example's inputs, as the program holds them (for the test's Python side).
EXAMPLE_INPUTS = {
    "theta": (1.8, 1.2, -1.35, -1.95),
    "dtheta": (0.5, -1.0, 1.5, -2.0),
    "ddtheta": (10.0, -20.0, 30.0, -40.0),
}


def model_example(name: str) -> str:
    """The README section: the example program for library ``name``, between the markers."""
    body = _MAIN_C.substitute(name=name)
    return (
        "Example: main.c (forward kinematics, inverse kinematics, inverse dynamics)\n\n"
        f"{BEGIN}\n{body}{END}\n"
    )
