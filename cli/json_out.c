/* The run object of DESIGN section 4 as JSON, through jansson, and the
 * writer of every JSON document (cli_json_dump).  Reals are the shortest
 * decimals that read back to the same double; a value that is not finite
 * (no reference, an identically zero exact output) is null, as JSON has no
 * NaN. */
#include "cli.h"
#include "json_util.h"

#include <jansson.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

double cli_roundoff_share(const deco_result *r, int i) {
  double ro = deco_result_roundoff_error(r, i), e = deco_result_max_abs_error(r, i);
  if (!isfinite(ro) || !isfinite(e)) return NAN;
  if (e <= 0.0) return ro > 0.0 ? 1.0 : NAN;
  return ro >= e ? 1.0 : ro / e;
}

/* Sets key to value (a new reference); remembers any failure in *ok. */
static json_t *outputs_array(const deco_result *r, const deco_system *sys, int *ok) {
  json_t *arr = json_array();
  if (!arr) {
    *ok = 0;
    return NULL;
  }
  for (int i = 0; i < deco_result_noutputs(r); i++) {
    json_t *o = json_object();
    if (!o || json_array_append_new(arr, o) != 0) {
      *ok = 0;
      break;
    }
    put(o, "name", json_string(deco_system_output_name(sys, i)), ok);
    put(o, "unit", json_string(deco_system_output_unit(sys, i)), ok);
    put(o, "final", real_or_null(deco_result_final(r, i)), ok);
    put(o, "exact_final", real_or_null(deco_result_exact_final(r, i)), ok);
    put(o, "max_abs_error", real_or_null(deco_result_max_abs_error(r, i)), ok);
    put(o, "max_rel_error", real_or_null(deco_result_max_rel_error(r, i)), ok);
    /* Single runs: the round-off against the double run at the same step,
     * and its share of the error (null in double). */
    double ro = deco_result_roundoff_error(r, i);
    put(o, "roundoff_error", real_or_null(ro), ok);
    put(o, "roundoff_share", real_or_null(cli_roundoff_share(r, i)), ok);
    /* Jacobi runs: the largest difference from the stage run at the same
     * step (null with reference none, and for stage runs). */
    put(o, "coupling_error", real_or_null(deco_result_coupling_error(r, i)), ok);
  }
  return arr;
}

static json_t *run_object(const char *model, const cli_sets *sets, const deco_settings *s,
                          const deco_result *r, const deco_system *sys,
                          const cli_target_json *t, const deco_model *mdl) {
  json_t *o = json_object();
  int ok = o != NULL;
  if (!ok) return NULL;
  put(o, "model", json_string(model), &ok);
  put(o, "set", cli_sets_json(sets), &ok);
  put(o, "method", json_string(deco_result_method(r)), &ok);
  put(o, "h", real_or_null(deco_result_h(r)), &ok);
  put(o, "t_end", real_or_null(s->t_end), &ok);
  put(o, "dt_out", real_or_null(s->dt_out), &ok);
  put(o, "precision", json_string(s->precision), &ok);
  put(o, "backend", json_string(deco_result_backend(r)), &ok);
  put(o, "workers", json_integer(deco_result_workers(r)), &ok);
  put(o, "coupling", json_string(s->coupling), &ok);
  int dense = 0;
  double rho = deco_result_coupling_radius(r, &dense);
  int jac = deco_result_jacobi(r);
  put(o, "coupling_step", jac ? real_or_null(deco_result_coupling_step(r)) : json_null(), &ok);
  put(o, "coupling_radius", jac ? real_or_null(rho) : json_null(), &ok);
  put(o, "coupling_radius_method",
      jac && isfinite(rho) ? json_string(dense ? "eigenvalues" : "arnoldi") : json_null(),
      &ok);
  const char *cnote = deco_result_coupling_note(r);
  put(o, "coupling_error_note", cnote ? json_string(cnote) : json_null(), &ok);
  put(o, "reference", json_string(cli_reference_name(deco_result_reference(r))), &ok);
  put(o, "delays", cli_delays_json(mdl, NULL), &ok);
  put(o, "outputs", outputs_array(r, sys, &ok), &ok);
  put(o, "steps", json_integer(deco_result_steps(r)), &ok);
  put(o, "rejected", json_integer(deco_result_rejected(r)), &ok);
  put(o, "wall_s", real_or_null(deco_result_wall_s(r)), &ok);
  double c0 = deco_result_comm_share(r, 0), c1 = deco_result_comm_share(r, 1);
  json_t *comm = isnan(c0) ? json_null() : json_object();
  if (comm && !isnan(c0)) {
    put(comm, "min", json_real(c0), &ok);
    put(comm, "max", json_real(c1), &ok);
  }
  put(o, "comm_share", comm, &ok);
  deco_realtime rt;
  json_t *rto = deco_result_realtime(r, &rt) ? json_object() : json_null();
  if (rto && json_is_object(rto)) {
    put(rto, "factor", real_or_null(rt.factor), &ok);
    put(rto, "overrun", json_string(rt.skip ? "skip" : "catchup"), &ok);
    put(rto, "frames", json_integer(rt.frames), &ok);
    put(rto, "overruns", json_integer(rt.overruns), &ok);
    put(rto, "lateness_p50_us", real_or_null(rt.lateness_p50_us), &ok);
    put(rto, "lateness_p99_us", real_or_null(rt.lateness_p99_us), &ok);
    put(rto, "lateness_max_us", real_or_null(rt.lateness_max_us), &ok);
  }
  put(o, "realtime", rto, &ok);
  double wait_s = NAN, drain_s = NAN;
  json_t *sk = deco_result_sink(r, &wait_s, &drain_s) ? json_object() : json_null();
  if (sk && json_is_object(sk)) {
    put(sk, "wait_s", real_or_null(wait_s), &ok);
    put(sk, "drain_s", real_or_null(drain_s), &ok);
  }
  put(o, "sink", sk, &ok);
  if (t) {
    put(o, "target", real_or_null(t->target), &ok);
    put(o, "target_met", json_boolean(t->met), &ok);
    put(o, "method_chosen", json_boolean(t->method_chosen), &ok);
    put(o, "limited_by_dt_out", json_boolean(t->limited_by_dt_out), &ok);
    put(o, "search_runs", json_integer(t->search_runs), &ok);
  }
  if (!ok) {
    json_decref(o);
    return NULL;
  }
  return o;
}

json_t *cli_sets_json(const cli_sets *sets) {
  if (!sets || sets->n == 0) return json_null();
  json_t *o = json_object();
  for (int i = 0; o && i < sets->n; i++)
    if (json_object_set_new(o, sets->name[i], json_real(sets->value[i])) != 0) {
      json_decref(o);
      return NULL;
    }
  return o;
}

void cli_sets_text(const cli_sets *sets, char *buf, size_t size) {
  size_t at = 0;
  if (size) buf[0] = '\0';
  for (int i = 0; sets && i < sets->n && at < size; i++) {
    char v[DECO_SHORTEST_MAX];
    deco_format_shortest(sets->value[i], v);
    int w = snprintf(buf + at, size - at, "%s%s = %s", i ? ", " : "", sets->name[i], v);
    at = w > 0 ? at + (size_t)w : size;
  }
}

void cli_print_sets(FILE *out, const cli_sets *sets) {
  if (!sets || sets->n == 0) return;
  /* CLI_MAX_SETS names of up to DECO_LANG_MAX_NAME bytes with their values. */
  char text[CLI_MAX_SETS * (DECO_LANG_MAX_NAME + DECO_SHORTEST_MAX + 5)];
  cli_sets_text(sets, text, sizeof text);
  fprintf(out, "set        %s\n", text);
}

/* jansson writes reals with %.17g and has no other format (2.14): its text
 * is rewritten here, each real outside a string replaced by the shortest
 * decimal that reads back as the same double (deco_format_shortest), with
 * ".0" kept on an integral one so that it stays a real for every reader.
 * Integers and strings pass as they are. */
int cli_json_dump(json_t *o, FILE *f) {
  char *text = json_dumps(o, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(17));
  if (!text) return -1;
  int rc = 0;
  const char *p = text;
  while (*p && rc == 0) {
    if (*p == '"') {
      /* A string, escapes included, as it is. */
      const char *q = p + 1;
      while (*q && *q != '"') q += (*q == '\\' && q[1]) ? 2 : 1;
      if (*q) q++;
      rc = fwrite(p, 1, (size_t)(q - p), f) == (size_t)(q - p) ? 0 : -1;
      p = q;
    } else if (*p == '-' || (*p >= '0' && *p <= '9')) {
      const char *q = p;
      int real = 0;
      while (*q && strchr("+-0123456789.eE", *q)) {
        real |= *q == '.' || *q == 'e' || *q == 'E';
        q++;
      }
      char num[DECO_SHORTEST_MAX + 2];
      if (real) {
        int n = deco_format_shortest(strtod(p, NULL), num);
        if (!strpbrk(num, ".e")) memcpy(num + n, ".0", 3);
        rc = fputs(num, f) == EOF ? -1 : 0;
      } else {
        rc = fwrite(p, 1, (size_t)(q - p), f) == (size_t)(q - p) ? 0 : -1;
      }
      p = q;
    } else {
      rc = fputc(*p, f) == EOF ? -1 : 0;
      p++;
    }
  }
  free(text);
  if (rc != 0 || fputc('\n', f) == EOF) return -1;
  return 0;
}

int cli_write_json(FILE *f, const char *model, const cli_sets *sets, const deco_settings *s,
                   const deco_result *r, const deco_system *sys, const cli_target_json *target,
                   const deco_model *mdl) {
  json_t *o = run_object(model, sets, s, r, sys, target, mdl);
  if (!o) return -1;
  int rc = cli_json_dump(o, f);
  json_decref(o);
  return rc;
}
