/* Evaluate an exported octo_casadi right-hand side from C and print its outputs.
 *
 * Uses only the header and the source that octo_casadi.export_model writes (c/<prefix>_dae.h,
 * c/<prefix>_dae.c): no CasADi library. Build, for example:
 *
 *   gcc -O2 -c EXPORT/c/octo_arm_dae.c -o octo_arm_dae.o
 *   gcc -O2 -I EXPORT/c eval_rhs.c octo_arm_dae.o -o eval_rhs -lm
 *
 * and for another function or prefix add -DRHS=octo_arm_ode -DRHS_HEADER='"octo_arm_ode.h"'.
 *
 * Usage: eval_rhs INPUT
 *   INPUT holds whitespace-separated numbers: the nonzeros of every input of the function in
 *   order (for the DAE: t, x, z, p, u; column-major).
 * Prints one line per output: its name, its number of nonzeros, then the nonzeros with 17
 * significant digits. Exit status 0 on success, 2 on bad input, 1 if the function fails.
 */
#include <stdio.h>
#include <stdlib.h>

#ifndef RHS
#define RHS octo_arm_dae
#endif
#ifndef RHS_HEADER
#define RHS_HEADER "octo_arm_dae.h"
#endif
#include RHS_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)

/* Number of nonzeros of a sparsity pattern in CasADi's compressed format:
 * {nrow, ncol, 1} for a dense matrix, else {nrow, ncol, colind[0..ncol], row[0..nnz-1]}. */
static casadi_int nnz_of(const casadi_int *sp) {
  casadi_int nrow = sp[0], ncol = sp[1];
  if (sp[2] == 1) return nrow * ncol;
  return sp[2 + ncol];
}

int main(int argc, char **argv) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, j, n_in, n_out;
  const casadi_real **arg;
  casadi_real **res, *w;
  casadi_int *iw;
  FILE *fh;
  int mem, flag;

  if (argc != 2) {
    fprintf(stderr, "usage: %s INPUT\n", argv[0]);
    return 2;
  }
  fh = fopen(argv[1], "r");
  if (!fh) {
    perror(argv[1]);
    return 2;
  }
  CAT(RHS, _work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  n_in = CAT(RHS, _n_in)();
  n_out = CAT(RHS, _n_out)();
  arg = calloc((size_t)(sz_arg > n_in ? sz_arg : n_in), sizeof *arg);
  res = calloc((size_t)(sz_res > n_out ? sz_res : n_out), sizeof *res);
  iw = malloc((size_t)(sz_iw + 1) * sizeof *iw);
  w = malloc((size_t)(sz_w + 1) * sizeof *w);
  if (!arg || !res || !iw || !w) return 1;

  for (i = 0; i < n_in; ++i) {
    casadi_int nz = nnz_of(CAT(RHS, _sparsity_in)(i));
    casadi_real *buf = malloc((size_t)(nz + 1) * sizeof *buf);
    if (!buf) return 1;
    for (j = 0; j < nz; ++j) {
      if (fscanf(fh, "%lf", &buf[j]) != 1) {
        fprintf(stderr, "%s: input %s needs %lld numbers, the file ended after %lld\n", argv[1],
                CAT(RHS, _name_in)(i), (long long)nz, (long long)j);
        return 2;
      }
    }
    arg[i] = buf;
  }
  fclose(fh);
  for (i = 0; i < n_out; ++i) {
    res[i] = malloc((size_t)(nnz_of(CAT(RHS, _sparsity_out)(i)) + 1) * sizeof **res);
    if (!res[i]) return 1;
  }

  CAT(RHS, _incref)();
  mem = CAT(RHS, _checkout)();
  flag = RHS(arg, res, iw, w, mem);
  CAT(RHS, _release)(mem);
  CAT(RHS, _decref)();
  if (flag) {
    fprintf(stderr, "evaluation failed with flag %d\n", flag);
    return 1;
  }
  for (i = 0; i < n_out; ++i) {
    casadi_int nz = nnz_of(CAT(RHS, _sparsity_out)(i));
    printf("%s %lld", CAT(RHS, _name_out)(i), (long long)nz);
    for (j = 0; j < nz; ++j) printf(" %.17g", res[i][j]);
    printf("\n");
  }
  return 0;
}
