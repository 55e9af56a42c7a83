/* SPDX-License-Identifier: MIT */
/*
 * The C ABI of a compiled PMPC problem (version 1).
 *
 * A shared object exports one function,
 *
 *     const nidmpc_problem_v1* nidmpc_get_problem_v1(void);
 *
 * returning a pointer to a static, immutable table: the problem's dimensions and the functions
 * the sweeps call. nidmpc.symbolic generates such objects from CasADi expressions; any C code
 * that fills the table the same way is a problem too (nidmpc::load_compiled_problem in
 * compiled_problem.hpp loads it). Every function must be thread-safe (no writable static state)
 * and must not allocate; all arrays are double, dense, and never alias each other.
 *
 * With n = state_dim, m = param_dim and z = [p; dt] (m + 1 directions):
 *
 *   dynamics(x[n], p[m], t, f[n], cost[1])
 *       f = f(x, p, t) and cost = L(x, p, t).
 *   derivatives(x, p, t, f[n], cost[1], df_dx[n*n], df_dp[n*m], df_dt[n],
 *               dcost_dx[n], dcost_dp[m], dcost_dt[1])
 *       values and all first derivatives; df_dx and df_dp are column-major (entry (i, j) of
 *       df_dx = ∂f_i/∂x_j is df_dx[i + n*j]).
 *   adjoint(x, p, t, bar_f[n], bar_cost, bar_x[n], bar_p[m], bar_t[1])
 *       the vector-Jacobian product: bar_x = ∂x fᵀ bar_f + ∂x Lᵀ bar_cost,
 *       bar_p = ∂p fᵀ bar_f + ∂p Lᵀ bar_cost (written, not added), bar_t = ∂t f · bar_f +
 *       ∂t L bar_cost.
 *   tangent(x, p, t, dx[n*(m+1)], dtime, f[n], cost[1], df[n*(m+1)], dcost[m+1])
 *       f and L with their Jacobian-vector products along the m + 1 directions of z: dx and df
 *       are row-major (entry (i, j), state i along direction j, is dx[i*(m+1) + j]); column j of
 *       df is ∂x f dx_j + ∂p f e_j for j < m and ∂x f dx_m + ∂t f dtime for j = m, and dcost the
 *       same of L.
 *   horizon_cost(dt), horizon_cost_derivative(dt)
 *       C(Δt) and C'(Δt).
 *   parameter_lower_bound
 *       m lower bounds on p (the edge of the problem's domain; -HUGE_VAL for none), or NULL.
 *
 * A loader checks abi_version == NIDMPC_PROBLEM_ABI_VERSION and struct_size >= the size it
 * knows; later versions only append members.
 */
#ifndef NIDMPC_C_PROBLEM_H
#define NIDMPC_C_PROBLEM_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define NIDMPC_PROBLEM_ABI_VERSION 1
#define NIDMPC_PROBLEM_SYMBOL "nidmpc_get_problem_v1"

typedef struct nidmpc_problem_v1 {
  uint32_t abi_version; /* NIDMPC_PROBLEM_ABI_VERSION */
  uint32_t struct_size; /* sizeof(nidmpc_problem_v1) */
  int32_t state_dim;    /* n >= 1 */
  int32_t param_dim;    /* m >= 1 */
  const char* name;     /* for messages; may be NULL */
  void (*dynamics)(const double* x, const double* p, double t, double* f, double* cost);
  void (*derivatives)(const double* x, const double* p, double t, double* f, double* cost,
                      double* df_dx, double* df_dp, double* df_dt, double* dcost_dx,
                      double* dcost_dp, double* dcost_dt);
  void (*adjoint)(const double* x, const double* p, double t, const double* bar_f, double bar_cost,
                  double* bar_x, double* bar_p, double* bar_t);
  void (*tangent)(const double* x, const double* p, double t, const double* dx, double dtime,
                  double* f, double* cost, double* df, double* dcost);
  double (*horizon_cost)(double dt);
  double (*horizon_cost_derivative)(double dt);
  const double* parameter_lower_bound;
} nidmpc_problem_v1;

typedef const nidmpc_problem_v1* (*nidmpc_problem_v1_entry)(void);

#ifdef __cplusplus
}
#endif

#endif /* NIDMPC_C_PROBLEM_H */
