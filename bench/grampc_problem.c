/* SPDX-License-Identifier: MIT
 *
 * The paper's PMPC problem (Sec. V, corrected forms) written against GRAMPC's problem interface
 * (its probfct.h), so that GRAMPC can be timed on it beside nidmpc (bench/grampc_peer.cpp). Our
 * own code: GRAMPC's sources are not part of this repository; bench/harness/peers.py compiles
 * them from the directory NIDMPC_GRAMPC_DIR names, together with this file, outside the tree.
 *
 * States x = [x, y, theta], one parameter p = [l], the horizon T free (OptimTime), one control
 * that nothing depends on (GRAMPC needs Nu >= 1; OptimControl is off). With e = k (r(t) - [x, y])
 * + rdot(t), n = [cos theta, sin theta]: v = n . e - k l, w = n_perp . e / l, f = [v cos theta,
 * v sin theta, w], l(t, x, p) = (1 - beta) ((l_w / r_w) w)^2 + beta l^2 and V(T) = c / T.
 * GRAMPC's time argument runs from 0 over the horizon; the absolute time is param->t0 + t.
 */

#include "grampc_problem.h"

#include <math.h>

#include "probfct.h"

typedef struct {
  double c, s, e1, e2, rho, sigma, v, w;
} Terms;

static void terms(Terms *q, double t, const double *x, double l, const NidmpcGrampcProblem *pr) {
  const double k = pr->gain, ca = cos(pr->omega * t), sa = sin(pr->omega * t);
  const double r1 = pr->a * ca, r2 = pr->b * sa;
  const double rd1 = -pr->a * pr->omega * sa, rd2 = pr->b * pr->omega * ca;
  q->c = cos(x[2]);
  q->s = sin(x[2]);
  q->e1 = k * (r1 - x[0]) + rd1;
  q->e2 = k * (r2 - x[1]) + rd2;
  q->rho = q->c * q->e1 + q->s * q->e2;
  q->sigma = -q->s * q->e1 + q->c * q->e2;
  q->v = q->rho - k * l;
  q->w = q->sigma / l;
}

#define PROBLEM ((const NidmpcGrampcProblem *)userparam)
#define ABS_T (param->t0 + t)

void ocp_dim(typeInt *Nx, typeInt *Nu, typeInt *Np, typeInt *Ng, typeInt *Nh, typeInt *NgT,
             typeInt *NhT, typeUSERPARAM *userparam) {
  (void)userparam;
  *Nx = 3;
  *Nu = 1;
  *Np = 1;
  *Ng = 0;
  *Nh = 0;
  *NgT = 0;
  *NhT = 0;
}

void ffct(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p,
          const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  (void)u;
  terms(&q, ABS_T, x, p[0], PROBLEM);
  out[0] = q.v * q.c;
  out[1] = q.v * q.s;
  out[2] = q.w;
}

/* (df/dx)^T vec */
void dfdx_vec(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p, ctypeRNum *vec,
              const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  const double k = PROBLEM->gain, l = p[0];
  (void)u;
  terms(&q, ABS_T, x, l, PROBLEM);
  /* v_x = [-k c, -k s, sigma], w_x = [k s / l, -k c / l, -rho / l] */
  const double bv = q.c * vec[0] + q.s * vec[1];
  out[0] = -k * q.c * bv + k * q.s / l * vec[2];
  out[1] = -k * q.s * bv - k * q.c / l * vec[2];
  out[2] = q.sigma * bv + q.v * (q.c * vec[1] - q.s * vec[0]) - q.rho / l * vec[2];
}

void dfdu_vec(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p, ctypeRNum *vec,
              const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  (void)t, (void)x, (void)u, (void)p, (void)vec, (void)param, (void)userparam;
  out[0] = 0.0;
}

/* (df/dp)^T vec: v_l = -k, w_l = -sigma / l^2 */
void dfdp_vec(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p, ctypeRNum *vec,
              const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  const double k = PROBLEM->gain, l = p[0];
  (void)u;
  terms(&q, ABS_T, x, l, PROBLEM);
  out[0] = -k * (q.c * vec[0] + q.s * vec[1]) - q.sigma / (l * l) * vec[2];
}

void lfct(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p,
          const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  (void)u;
  terms(&q, ABS_T, x, p[0], PROBLEM);
  out[0] = PROBLEM->wheel_weight * q.w * q.w + PROBLEM->beta * p[0] * p[0];
}

void dldx(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p,
          const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  const double k = PROBLEM->gain, l = p[0];
  (void)u;
  terms(&q, ABS_T, x, l, PROBLEM);
  const double g = 2.0 * PROBLEM->wheel_weight * q.w;
  out[0] = g * k * q.s / l;
  out[1] = -g * k * q.c / l;
  out[2] = -g * q.rho / l;
}

void dldu(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p,
          const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  (void)t, (void)x, (void)u, (void)p, (void)param, (void)userparam;
  out[0] = 0.0;
}

void dldp(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p,
          const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  Terms q;
  const double l = p[0];
  (void)u;
  terms(&q, ABS_T, x, l, PROBLEM);
  out[0] = -2.0 * PROBLEM->wheel_weight * q.w * q.sigma / (l * l) + 2.0 * PROBLEM->beta * l;
}

void Vfct(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, const typeGRAMPCparam *param,
          typeUSERPARAM *userparam) {
  (void)x, (void)p, (void)param;
  out[0] = PROBLEM->horizon_weight / T;
}

void dVdx(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, const typeGRAMPCparam *param,
          typeUSERPARAM *userparam) {
  (void)T, (void)x, (void)p, (void)param, (void)userparam;
  out[0] = out[1] = out[2] = 0.0;
}

void dVdp(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, const typeGRAMPCparam *param,
          typeUSERPARAM *userparam) {
  (void)T, (void)x, (void)p, (void)param, (void)userparam;
  out[0] = 0.0;
}

void dVdT(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, const typeGRAMPCparam *param,
          typeUSERPARAM *userparam) {
  (void)x, (void)p, (void)param;
  out[0] = -PROBLEM->horizon_weight / (T * T);
}

/* No constraints and no mass matrix: the interface's remaining functions do nothing. */
#define NO_CONSTRAINT(name)                                                       \
  void name(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p, \
            const typeGRAMPCparam *param, typeUSERPARAM *userparam) {             \
    (void)out, (void)t, (void)x, (void)u, (void)p, (void)param, (void)userparam;  \
  }
#define NO_CONSTRAINT_VEC(name)                                                                   \
  void name(typeRNum *out, ctypeRNum t, ctypeRNum *x, ctypeRNum *u, ctypeRNum *p, ctypeRNum *vec, \
            const typeGRAMPCparam *param, typeUSERPARAM *userparam) {                             \
    (void)out, (void)t, (void)x, (void)u, (void)p, (void)vec, (void)param, (void)userparam;       \
  }
#define NO_TERMINAL(name)                                                                         \
  void name(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, const typeGRAMPCparam *param, \
            typeUSERPARAM *userparam) {                                                           \
    (void)out, (void)T, (void)x, (void)p, (void)param, (void)userparam;                           \
  }
#define NO_TERMINAL_VEC(name)                                                       \
  void name(typeRNum *out, ctypeRNum T, ctypeRNum *x, ctypeRNum *p, ctypeRNum *vec, \
            const typeGRAMPCparam *param, typeUSERPARAM *userparam) {               \
    (void)out, (void)T, (void)x, (void)p, (void)vec, (void)param, (void)userparam;  \
  }

NO_CONSTRAINT(gfct)
NO_CONSTRAINT_VEC(dgdx_vec)
NO_CONSTRAINT_VEC(dgdu_vec)
NO_CONSTRAINT_VEC(dgdp_vec)
NO_CONSTRAINT(hfct)
NO_CONSTRAINT_VEC(dhdx_vec)
NO_CONSTRAINT_VEC(dhdu_vec)
NO_CONSTRAINT_VEC(dhdp_vec)
NO_TERMINAL(gTfct)
NO_TERMINAL_VEC(dgTdx_vec)
NO_TERMINAL_VEC(dgTdp_vec)
NO_TERMINAL_VEC(dgTdT_vec)
NO_TERMINAL(hTfct)
NO_TERMINAL_VEC(dhTdx_vec)
NO_TERMINAL_VEC(dhTdp_vec)
NO_TERMINAL_VEC(dhTdT_vec)
NO_CONSTRAINT(dfdx)
NO_CONSTRAINT(dfdxtrans)
NO_CONSTRAINT(dfdt)
NO_CONSTRAINT_VEC(dHdxdt)

void Mfct(typeRNum *out, const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  (void)out, (void)param, (void)userparam;
}

void Mtrans(typeRNum *out, const typeGRAMPCparam *param, typeUSERPARAM *userparam) {
  (void)out, (void)param, (void)userparam;
}
