/* SPDX-License-Identifier: MIT
 * The constants of the paper's problem as bench/grampc_problem.c reads them from GRAMPC's
 * userparam; bench/grampc_peer.cpp fills them from nidmpc's TrackingProblem. */
#ifndef NIDMPC_BENCH_GRAMPC_PROBLEM_H_
#define NIDMPC_BENCH_GRAMPC_PROBLEM_H_

typedef struct {
  double beta;           /* beta in (0, 1) */
  double wheel_weight;   /* (1 - beta) (l_w / r_w)^2 */
  double gain;           /* k */
  double horizon_weight; /* c of V(T) = c / T */
  double a, b, omega;    /* the ellipse r(t) = [a cos(omega t), b sin(omega t)] */
} NidmpcGrampcProblem;

#endif
